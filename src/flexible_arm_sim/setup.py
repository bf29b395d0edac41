"""Install the flexible_arm_sim package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'flexible_arm_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='DOB control team',
    maintainer_email='dob@example.com',
    description='Flexible-joint manipulator simulator node (Yun & Su 2014, eq. (19)); '
                'the paper two-link arm or any joint count from YAML.',
    license='Apache-2.0',
    tests_require=['pytest'],
    # plain scripts, not console_scripts: they install the signal handlers before any slow
    # import (see scripts/sim_node); installed to lib/flexible_arm_sim like console scripts
    scripts=['scripts/sim_node', 'scripts/command_echo'],
)
