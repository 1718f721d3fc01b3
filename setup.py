from glob import glob

from setuptools import find_packages, setup

package_name = "space_robot_impedance"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.*")),
        ("share/" + package_name + "/config/sweeps", glob("config/sweeps/*.yaml")),
        ("share/" + package_name + "/config/viewers", glob("config/viewers/*.*")),
        # one folder per example robot: its URDF and its parameter file
        *(
            ("share/" + package_name + "/" + folder, glob(folder + "/*.*"))
            for folder in sorted(glob("config/robots/*"))
        ),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="space_robot_impedance maintainers",
    maintainer_email="maintainers@space-robot-impedance.invalid",
    description="Impedance control of a free-floating space robot grasping a tumbling target.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "free_floating_sim = space_robot_impedance.ros.executables:free_floating_sim",
            "impedance_controller = space_robot_impedance.ros.executables:impedance_controller",
            "impedance_controller_managed = "
            "space_robot_impedance.ros.executables:impedance_controller_managed",
            "bag_recorder = space_robot_impedance.ros.executables:bag_recorder",
            "composed = space_robot_impedance.ros.executables:composed",
            "run_scenarios = space_robot_impedance.tools.run_scenarios:main",
            "stability_report = space_robot_impedance.tools.stability_report:main",
            "envelope_report = space_robot_impedance.tools.envelope_report:main",
            "plot_figures = space_robot_impedance.tools.plot_figures:main",
            "bag_reindex = space_robot_impedance.tools.bag_reindex:main",
            "sweep = space_robot_impedance.tools.sweep:main",
            "render = space_robot_impedance.tools.render:main",
            "compile_kernels = space_robot_impedance.tools.compile_kernels:main",
        ],
    },
)
