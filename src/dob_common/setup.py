"""Install the dob_common package (ament_python)."""

from setuptools import find_packages, setup

package_name = 'dob_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['fastdds_loopback.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='DOB control team',
    maintainer_email='dob@example.com',
    description='ROS-free core of the DOB stack, parameter tables and the node runner.',
    license='Apache-2.0',
    tests_require=['pytest'],
)
