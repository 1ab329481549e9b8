from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'eval_recorder'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='The recorder node (every topic to a rosbag2 MCAP, CAN trace) and the replay node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eval_recorder_node = eval_recorder.recorder_node:main',
            'eco-replay = eval_recorder.replay:main',
        ],
    },
)
