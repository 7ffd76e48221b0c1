"""Parameters of the generic plant and controller nodes (pure specs: the batch path, the
harness and the graph description use them to tell node parameters from model parameters).

Start-up-only parameters are declared read-only (``ros2 param set`` is refused); the ones in
``*_RUNTIME`` are validated by the node's set-parameters callback and take effect at once.
"""
from __future__ import annotations

from .params import Param

PLANT_NODE_PARAMS = (
    Param('time_mode', 'lockstep', 'lockstep: wait for the command answering each state; realtime: wall-clock schedule',
          '', 'str', choices=('lockstep', 'realtime')),
    Param('dt', 0.0, 'control period (0: the model default)', 's', 'float', min=0.0),
    Param('duration', 0.0, 'simulated time to run (0: forever)', 's', 'float', min=0.0),
    Param('real_time_factor', 1.0, 'realtime mode: simulated seconds per wall second', '', 'float', min=1e-3, max=1e3),
    Param('wait_for_command', True, 'wait for a controller: lockstep steps on its command for each state, realtime '
          'holds its latest (false: free-run, zero input)', '', 'bool'),
    Param('wait_for_subscribers', 0, 'joint_states subscribers to wait for before t = 0', '', 'int', min=0),
    Param('wait_for_recorders', 0, 'subscribers every other data topic (outputs, markers, /clock) must have '
          'before t = 0', '', 'int', min=0),
    Param('wait_for_diagnostics', 0, '/diagnostics subscribers to wait for before t = 0', '', 'int', min=0),
    Param('command_timeout', 0.5, 'no valid effort_command for this wall time: WARN (log and /diagnostics); '
          'realtime also applies zero effort from then on', 's', 'float', min=0.0, exclusive_min=True),
    Param('command_wait', 5.0, 'realtime with a controller: control periods, from the publication of a state, '
          'that the next step waits for the command answering it before it applies the older one it holds '
          '(counted: held_commands); 0: never waits', '', 'float', min=0.0),
    Param('lockstep_timeout', 120.0, 'lockstep: stop with exit status 4 after this wall time without a command '
          '(0: wait for ever; the default outlasts a cold numba compile of the controller)', 's', 'float', min=0.0),
    Param('marker_period', 0.05, 'simulated time between MarkerArray drawings (0: off)', 's', 'float', min=0.0),
    Param('diagnostics_period', 1.0, 'wall time between /diagnostics reports (0: events only)', 's', 'float', min=0.0),
    Param('publish_clock', True, 'publish /clock with the simulation time while it has subscribers', '', 'bool'),
    Param('clock_period', 0.0, 'simulated time between /clock messages (0: every step)', 's', 'float', min=0.0),
    Param('start_paused', False, 'after the start handshake, publish the state at t = 0 and wait for ~/pause false '
          'or ~/step', '', 'bool'),
    Param('name_check_window', 5.0, 'wall time after start-up during which another node with this fully qualified '
          'name on the graph makes this one refuse to run (exit 2); an earlier admt_ros node with this name '
          'makes it refuse whenever its announcement arrives; 0 turns both checks off', 's', 'float', min=0.0),
    Param('record.dir', '', 'write every message this node produces on its per-step topics to a rosbag2/MCAP bag '
          'in this directory (created; must be new or empty), whether or not anyone subscribes, through the '
          "recorder's writer; closed on SIGINT/SIGTERM and at the end (empty: off; admt-ros run --record sets it)",
          '', 'str'),
    Param('exit_on_end', True, 'exit when duration is reached (false: stay, ~/reset starts again)', '', 'bool'),
    Param('thread_priority', 50, 'realtime mode: SCHED_FIFO priority of every thread of the node\'s process (DDS '
          'included), as ros2_control\'s controller_manager asks for its loop; given back if the process uses more '
          'than 90% of a core over 1 s; refused by the system: WARN and normal scheduling (0: normal scheduling; '
          'lockstep always runs with it)', '', 'int', min=0, max=99),
)
PLANT_RUNTIME = ('real_time_factor', 'command_timeout', 'command_wait', 'lockstep_timeout')

#: controller-node parameters besides the law's own, its reference.* and model.* parameters
#: (plant, reference and joints come first: they decide which other parameters exist)
CONTROLLER_NODE_PARAMS = (
    Param('model_mass_scale', 1.0, "scale of the controller model's masses/inertias (mismatch test)", '', 'float',
          min=0.0, exclusive_min=True),
    Param('wait_for_subscribers', 0, 'subscribers (besides the plant) every output topic must have before '
          '~/ready answers success (recorders, collectors)', '', 'int', min=0),
    Param('wait_for_diagnostics', 0, '/diagnostics subscribers to wait for before ~/ready answers success', '',
          'int', min=0),
    Param('reference_horizon', 10.0, 'the reference is checked reachable over [0, horizon] at start-up (and '
          'when a reference parameter changes)', 's', 'float', min=0.0),
    Param('reference_period', 0.0, 'simulated time between reference publications (0: with every command)', 's',
          'float', min=0.0),
    Param('diagnostics_period', 1.0, 'wall time between /diagnostics reports (0: events only)', 's', 'float', min=0.0),
    Param('name_check_window', 5.0, 'wall time after start-up during which another node with this fully qualified '
          'name on the graph makes this one refuse to run (exit 2); an earlier admt_ros node with this name '
          'makes it refuse whenever its announcement arrives; 0 turns both checks off', 's', 'float', min=0.0),
    Param('record.dir', '', 'write every message this node produces on its per-step topics to a rosbag2/MCAP bag '
          'in this directory (created; must be new or empty), whether or not anyone subscribes, through the '
          "recorder's writer; closed on SIGINT/SIGTERM and at the end (empty: off; admt-ros run --record sets it)",
          '', 'str'),
    Param('thread_priority', 0, 'SCHED_FIFO priority of every thread of the node\'s process (0: normal '
          'scheduling); admt-ros run and the generated launch files give a realtime graph\'s controller the '
          'plant\'s (see the plant\'s thread_priority)', '', 'int', min=0, max=99),
)
