"""Parameters of the generic plant node (pure specs: the batch path and the harness use
them to tell node parameters from model parameters in a scenario)."""
from __future__ import annotations

from .params import Param

PLANT_NODE_PARAMS = (
    Param('time_mode', 'lockstep', 'lockstep: wait for the command answering each state; realtime: wall-clock timer',
          '', 'str', choices=('lockstep', 'realtime')),
    Param('dt', 0.0, 'control period (0: the model default)', 's', 'float', min=0.0),
    Param('duration', 0.0, 'simulated time to run (0: forever)', 's', 'float', min=0.0),
    Param('real_time_factor', 1.0, 'realtime mode: simulated seconds per wall second', '', 'float', min=0.0, exclusive_min=True),
    Param('wait_for_command', True, 'lockstep: wait for effort_command after every state (false: free-run)', '', 'bool'),
    Param('wait_for_subscribers', 0, 'joint_states subscribers to wait for before t = 0', '', 'int', min=0),
    Param('wait_for_recorders', 0, 'subscribers every other published topic (outputs, markers, /clock, /diagnostics) '
          'must have before t = 0', '', 'int', min=0),
    Param('lockstep_resend', 0.25, 'lockstep: re-publish the state if no command came within this wall time', 's', 'float', min=0.0, exclusive_min=True),
    Param('command_timeout', 0.5, 'realtime: hold the last valid command this long, then apply zero effort', 's', 'float', min=0.0),
    Param('marker_period', 0.05, 'simulated time between MarkerArray drawings (0: off)', 's', 'float', min=0.0),
    Param('diagnostics_period', 1.0, 'simulated time between /diagnostics reports (0: off)', 's', 'float', min=0.0),
    Param('publish_clock', True, 'publish /clock with the simulation time', '', 'bool'),
    Param('exit_on_end', True, 'exit when duration is reached', '', 'bool'),
)
