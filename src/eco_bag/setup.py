from setuptools import find_packages, setup

PACKAGE = 'eco_bag'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='ROS-free rosbag2 MCAP library: write, read, check, recover; QoS YAML, '
                'message definitions, CDR.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco-bag = eco_bag.bag_cli:main',
        ],
    },
)
