from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'v2x_bridge'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='Standard SPaT from an on-board unit over UDP (ETSI SPATEM; SAE J2735 where '
                'its ASN.1 is supplied) into eco_spat/1 on /spat, with the RSU emulator\'s '
                'encoder.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'v2x_bridge_node = v2x_bridge.node:main',
        ],
    },
)
