from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'dbw_can_bridge'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
        ('share/' + PACKAGE + '/dbc', glob('dbc/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='DBC and CAN codec (counters, CRC-8), simulated drive-by-wire ECU with longitudinal vehicle model, CAN-to-ROS bridge.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'dbw_ecu_sim = dbw_can_bridge.ecu_sim:main',
            'dbw_bridge_node = dbw_can_bridge.bridge_node:main',
        ],
        # DBW profiles (dbw_can_bridge.profile_api); a lab adds its vehicle in its own package
        'eco_bench.dbw_profiles': [
            'eco_dbw = dbw_can_bridge.profiles.eco_dbw:EcoDbwProfile',
            'pacmod3 = dbw_can_bridge.profiles.pacmod3:Pacmod3Profile',
        ],
    },
)
