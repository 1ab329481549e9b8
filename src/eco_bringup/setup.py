from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'eco_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/cards', glob('config/cards/*.yaml')),
        ('share/' + PACKAGE + '/config/campaigns', glob('config/campaigns/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Eco-driving test bench team',
    maintainer_email='bench@eco-driving.invalid',
    description='Test cards, the eco-run process supervisor, campaigns and the launch file.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco-run = eco_bringup.run_cli:main',
            'eco-run-part = eco_bringup.part_cli:main',
            'eco-monitor = eco_bringup.monitor:main',
            'eco-campaign = eco_bringup.campaign:main',
            'eco-soak = eco_bringup.soak:main',
            'eco-sweep = eco_bringup.sim.sweep_cli:main',
            'eco-params = eco_bringup.param_files:main',
            'eco-bench = eco_bringup.benchmarks.cli:main',
        ],
    },
)
