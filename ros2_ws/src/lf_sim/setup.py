from setuptools import find_packages, setup

package_name = 'lf_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='lf developers',
    maintainer_email='lf@example.invalid',
    description='Simulator, mocap, sensor emulation, recorder, replay, analysis, batch experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'simulator = lf_sim.nodes.simulator:main',
            'mocap = lf_sim.nodes.mocap:main',
            'sensor = lf_sim.nodes.sensor:main',
            'recorder = lf_sim.nodes.recorder:main',
            'replay = lf_sim.nodes.replay:main',
            'analyze = lf_sim.nodes.analyze:main',
            'experiment = lf_sim.experiment:main',
            'composed = lf_sim.nodes.composed:main',
        ],
    },
)
