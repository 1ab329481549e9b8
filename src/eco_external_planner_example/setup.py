from setuptools import find_packages, setup

PACKAGE = 'eco_external_planner_example'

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
    description='An eco-driving planner as its own ROS 2 node, knowing only the topic '
                'contract of the bench.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco_external_planner_example = eco_external_planner_example.node:main',
        ],
    },
)
