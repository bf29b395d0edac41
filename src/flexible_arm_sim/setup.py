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
    description='Flexible-joint two-link manipulator simulator node (Yun & Su 2014, eq. (19)).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim_node = flexible_arm_sim.sim_node:main',
            'command_echo = flexible_arm_sim.command_echo:main',
        ],
    },
)
