from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'eco_planner_pkg'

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
    description='Rolling-horizon eco-driving planner node with plugins: stop-and-go benchmark, analytical (cubic), optimization (CasADi).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco_planner_node = eco_planner_pkg.node:main',
            'eco-planner = eco_planner_pkg.planner_cli:main',
        ],
        'eco_planner.planners': [
            'stop_and_go = eco_planner_pkg.plugins.stop_and_go:StopAndGoPlanner',
            'analytical = eco_planner_pkg.plugins.analytical:AnalyticalPlanner',
            'optimization = eco_planner_pkg.plugins.optimization:OptimizationPlanner',
            'external = eco_planner_pkg.plugins.external:ExternalPlanner',
        ],
    },
)
