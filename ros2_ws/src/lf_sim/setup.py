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
    description='Simulator, mocap, sensor emulation, recorder, replay, analysis, live view, '
                'batch experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'simulator = lf_sim.entry:simulator',
            'mocap = lf_sim.entry:mocap',
            'sensor = lf_sim.entry:sensor',
            'recorder = lf_sim.entry:recorder',
            'replay = lf_sim.entry:replay',
            'analyze = lf_sim.entry:analyze',
            'experiment = lf_sim.entry:experiment',
            'composed = lf_sim.entry:composed',
            'foxglove = lf_sim.entry:foxglove',
        ],
    },
)
