from setuptools import find_packages, setup

PACKAGE = 'eco_eval'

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
    description='Offline evaluation of recorded runs (U, R, G, RMSE, reports, plots) and '
                'open-loop re-planning.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eco-eval = eco_eval.evaluate_cli:main',
            'eco-replan = eco_eval.replan_cli:main',
        ],
    },
)
