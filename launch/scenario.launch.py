"""One scenario of the paper's study, as ``run_scenarios`` runs it: the simulator, the
controller (or both in one process: ``composed:=true``), robot_state_publisher and
``ros2 bag record``, with the same parameter files and
start-up matching (``space_robot_impedance.study.runs.scenario_launch``).

    ros2 launch space_robot_impedance scenario.launch.py family:=recommended case:=case1 \
        sensor:=realistic force_feedback:=family duration:=60.0 record:=true bag:=case1 \
        params_file:=my_arm.yaml [composed:=true]

The arguments are ``LAUNCH_ARGUMENTS`` (``ros2 launch ... --show-args`` lists them); the
runner's options match them (``test/test_launch.py``). The simulator exits at the end of the
run and the launch ends with it: the other processes are stopped, the recorder closes its
bag. Ctrl-C ends it earlier the same way.
"""

import os
import tempfile

import yaml
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from space_robot_impedance.params.resources import (
    PROFILES_VARIABLE,
    profiles_file,
    recorder_environment,
)
from space_robot_impedance.params.schema import load_parameter_files, validate
from space_robot_impedance.params.sim import SIM_PARAMETERS, SimConfig
from space_robot_impedance.study.runs.scenario_launch import LAUNCH_ARGUMENTS, scenario_launch
from space_robot_impedance.topics import COMPOSED_EXECUTABLE, CONTROLLER_NODE, SIM_NODE

PACKAGE = "space_robot_impedance"


def _processes(context):
    given = {a.name: LaunchConfiguration(a.name).perform(context) for a in LAUNCH_ARGUMENTS}
    for argument in LAUNCH_ARGUMENTS:
        if argument.choices and given[argument.name] not in argument.choices:
            raise ValueError(
                f"{argument.name}:={given[argument.name]}: must be one of {list(argument.choices)}"
            )
    record = given["record"] == "true"
    plan = scenario_launch(
        given["family"],
        given["case"],
        given["sensor"],
        float(given["duration"]),
        given["force_feedback"],
        record,
        int(given["cpu_dma_latency"]),
        [given["params_file"]] if given["params_file"] else [],
        exit_at_end=True,
    )
    overrides = os.path.join(tempfile.mkdtemp(prefix="scenario_launch_"), "overrides.yaml")
    with open(overrides, "w") as handle:
        yaml.safe_dump(plan.overrides, handle, sort_keys=False)
    files = [*plan.files, overrides]
    sim = SimConfig.from_params(
        validate(SIM_PARAMETERS, load_parameter_files(files, SIM_NODE), SIM_NODE)
    )
    # the package's Fast DDS profile (config/fastdds.xml) unless the user names one
    dds = {PROFILES_VARIABLE: profiles_file(os.environ)}
    composed = given["composed"] == "true"  # the controller in the simulator's process
    simulator = Node(
        package=PACKAGE,
        executable=COMPOSED_EXECUTABLE if composed else SIM_NODE,
        parameters=files,
        additional_env=dds,
        output="screen",
    )
    actions = [
        simulator,
        # the simulator exits at the run's end (exit_at_end): the launch ends with it, and
        # every other process is stopped (the recorder closes its bag)
        RegisterEventHandler(
            OnProcessExit(
                target_action=simulator,
                on_exit=[EmitEvent(event=Shutdown(reason="the run is over"))],
            )
        ),
        *(
            []
            if composed
            else [
                Node(
                    package=PACKAGE,
                    executable=CONTROLLER_NODE,
                    parameters=files,
                    additional_env=dds,
                    output="screen",
                )
            ]
        ),
        # the arm's transforms from /joint_states; the simulator publishes /robot_description
        Node(
            package="robot_state_publisher",
            executable="robot_state_publisher",
            parameters=[{"robot_description": sim.robot_description(), "use_sim_time": True}],
            remappings=[("robot_description", "robot_state_publisher/robot_description")],
        ),
    ]
    if record:
        bag = given["bag"] or f"{given['family']}_{given['case']}"
        actions.append(
            ExecuteProcess(
                cmd=[
                    "ros2",
                    "bag",
                    "record",
                    "-s",
                    "mcap",
                    "--use-sim-time",
                    "-o",
                    bag,
                    *plan.topics,
                ],
                additional_env=recorder_environment(os.environ),
                output="screen",
            )
        )
    return actions


def generate_launch_description():
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(
                    a.name,
                    default_value=a.default,
                    description=a.description,
                    **({"choices": list(a.choices)} if a.choices else {}),
                )
                for a in LAUNCH_ARGUMENTS
            ),
            OpaqueFunction(function=_processes),
        ]
    )
