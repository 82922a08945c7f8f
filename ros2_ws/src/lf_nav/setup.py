from setuptools import find_packages, setup

package_name = 'lf_nav'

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
    description='Leader-follower control law (pure numpy core) and the controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = lf_nav.entry:controller',
        ],
    },
)
