"""Install the dob_controller package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'dob_controller'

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
    description='Per-joint PD + disturbance observer controller node with swappable Q-filters.',
    license='Apache-2.0',
    tests_require=['pytest'],
    # a plain script, not a console_script: it installs the signal handlers before any slow
    # import (see scripts/controller_node); installed to lib/dob_controller like console scripts
    scripts=['scripts/controller_node'],
)
