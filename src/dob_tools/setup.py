"""Install the dob_tools package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'dob_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/design', glob('config/design/*.yaml')),
        ('share/' + package_name + '/config/experiments', glob('config/experiments/*.yaml')),
        ('share/' + package_name + '/config/certify', glob('config/certify/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='DOB control team',
    maintainer_email='dob@example.com',
    description='Q-filter design, MCAP recording, experiments and analysis for the DOB stack.',
    license='Apache-2.0',
    tests_require=['pytest'],
    # plain scripts, not console_scripts: they install the signal handlers before any slow
    # import (see scripts/recorder_node); installed to lib/dob_tools like console scripts
    scripts=['scripts/compose', 'scripts/recorder_node', 'scripts/set_profile'],
    entry_points={
        'console_scripts': [
            'design_qfilter = dob_tools.design.cli:main',
            'analyse_experiments = dob_tools.analysis.cli:main',
            'run_experiments = dob_tools.experiments.cli:main',
            'dob_bag = dob_tools.bag.cli:main',
            'identify_joints = dob_tools.identify.cli:main',
            'certify = dob_tools.certify.cli:main',
            'certify_search = dob_tools.certify.search:main',
        ],
    },
)
