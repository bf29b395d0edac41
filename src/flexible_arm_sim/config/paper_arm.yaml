# Vertical two-link arm with elastic joint shafts of Yun & Su, IEEE TCST 2014, Sec. IV.
# Read by flexible_arm_sim.params.load_arm_params. Units: SI (m, kg, kg m^2, N m/rad, N m s/rad).
gravity: 9.8          # Table A-1, g [m/s^2]
payload: 0.0          # point mass at the tip of link 2 [kg]; not in the paper (load variation)
links:                # Table A-1, base link first
  - length: 1.0       # l_1 [m]
    com: 0.5          # l_C1 [m]
    mass: 50.0        # m_1 [kg]
    inertia_com: 10.0 # I_C1 [kg m^2]
    rotor_mass: 5.0   # m_m1 [kg] (motor 1 sits on the base: no effect on the dynamics)
    rotor_inertia: 0.02  # I_m1 [kg m^2] (ditto)
    gear_ratio: 100.0 # k_1 [-] (reflected rotor inertia is J_M of Table C-I, not in J(q))
  - length: 1.0       # l_2 [m]
    com: 0.5          # l_C2 [m]
    mass: 50.0        # m_2 [kg]
    inertia_com: 10.0 # I_C2 [kg m^2]
    rotor_mass: 5.0   # m_m2 [kg] (carried by link 1 at the elbow)
    rotor_inertia: 0.02  # I_m2 [kg m^2] (rotor body carried by link 1, unreflected)
    gear_ratio: 100.0 # k_2 [-]
joints:               # Table C-I
  - name: joint1
    K_f: 12000.0      # K_f1 shaft stiffness [N m/rad]
    B: 40.0           # B_1 link-side viscous friction [N m s/rad]
    B_M: 40.0         # B_M1 rotor viscous friction [N m s/rad]
    J_M: 100.0        # J_M1 rotor inertia converted to the joint axis [kg m^2]
    J_n: 200.0        # J_n1 nominal joint inertia [kg m^2]
  - name: joint2
    K_f: 12000.0      # K_f2
    B: 40.0           # B_2
    B_M: 40.0         # B_M2
    J_M: 100.0        # J_M2
    J_n: 130.0        # J_n2
