from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'eco_control_pkg'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.csv')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='Longitudinal tracker (feed-forward + PID, delay compensation, pedal mapping, safe stop) sending throttle/brake over python-can.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco_tracker_node = eco_control_pkg.node:main',
        ],
    },
)
