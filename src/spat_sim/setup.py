from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'spat_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='Signal plan model, actuated red extension, V2X degradation and the SPaT generator; publishes /spat (eco_spat/1, codec in eco_common.spat_codec).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'spat_sim_node = spat_sim.node:main',
            'eco-sumo-honesty = spat_sim.sumo.honesty:main',
        ],
    },
)
