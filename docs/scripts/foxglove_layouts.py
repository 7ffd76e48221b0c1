"""Write docs/foxglove/<plant>.json: one Foxglove layout per plant kind, to import once
(Foxglove: Layouts > Import from file) and use with `admt-ros run ... --foxglove`.

    .venv/bin/python docs/scripts/foxglove_layouts.py

Each layout: a 3D panel (fixed frame ``world``, the plant's markers and frame transforms), a
plot of the joint positions against sim time (header stamps) with their units, a plot of
the plant's task output, /diagnostics, the node parameters, and buttons calling the plant's
~/pause, ~/step and ~/reset through the view. test/test_foxglove_layouts.py checks that
every topic, joint and service named exists for that plant and that the files are current.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

#: kind -> (scenario whose graph the layout is written for, joints plotted, task plot title, task paths)
SPECS = {
    'continuum': ('continuum_circle_smbsc', None, 'end effector x, z [m] and reference',
                  [('end_effector.point.x', 'x [m]'), ('end_effector.point.z', 'z [m]'),
                   ('end_effector_reference.point.x', 'x ref [m]'), ('end_effector_reference.point.z', 'z ref [m]')]),
    'prr3': ('prr3_rehab_fuzzy', None, 'platform position [m]',
             [('platform.pose.position.x', 'x [m]'), ('platform.pose.position.y', 'y [m]'),
              ('platform.pose.position.z', 'z [m]')]),
    'fourbar': ('fourbar_clearance', None, 'contact force [N]', [('contact.position[0]', 'force [N]')]),
    'train': ('train_passenger', ['carbody_y', 'carbody_z', 'carbody_roll', 'carbody_pitch', 'carbody_yaw'],
              'floor accelerations [m/s²]',
              [('imu_front.linear_acceleration.y', 'front y [m/s²]'), ('imu_front.linear_acceleration.z', 'front z [m/s²]'),
               ('imu_rear.linear_acceleration.y', 'rear y [m/s²]'), ('imu_rear.linear_acceleration.z', 'rear z [m/s²]')]),
}
ANGLES = ('theta', 'crank', 'coupler', 'rocker', 'roll', 'pitch', 'yaw')


def unit(joint: str) -> str:
    return 'rad' if any(a in joint for a in ANGLES) else 'm'


def layout(kind: str) -> dict:
    from admt_ros.core import graph, registry, scenario
    name, joints, task_title, task = SPECS[kind]
    g = graph.build(scenario.load(name))
    ns = g.ns
    names = list(registry.plant_class(kind)().joint_names)
    joints = joints or names
    plant = f'{ns}/{kind}_plant'
    path = lambda p, label: {'value': f'{ns}/{p}', 'enabled': True, 'timestampMethod': 'headerStamp',  # noqa: E731
                             'label': label}
    units = sorted({unit(j) for j in joints})
    cfg = {
        '3D!scene': {
            'followMode': 'follow-none', 'followTf': 'world',
            'scene': {'transforms': {'showLabel': True, 'axisScale': 0.5}},
            'topics': {f'{ns}/markers': {'visible': True}, f'{ns}/frame_transforms': {'visible': True}},
            'layers': {'grid': {'visible': True, 'layerId': 'foxglove.Grid', 'frameId': 'world',
                                'size': 10, 'divisions': 10, 'position': [0, 0, 0], 'rotation': [0, 0, 0]}},
            'transforms': {f'frame:{f}': {'visible': True} for f in ['world']},
        },
        'Plot!joints': {
            'title': f'{kind} joint positions [{", ".join(units)}]',
            'paths': [path(f'joint_states.position[{names.index(j)}]', f'{j} [{unit(j)}]') for j in joints],
            'xAxisVal': 'timestamp', 'showLegend': True, 'legendDisplay': 'floating', 'showXAxisLabels': True,
            'showYAxisLabels': True, 'sidebarDimension': 240,
        },
        'Plot!task': {
            'title': task_title, 'paths': [path(p, label) for p, label in task], 'xAxisVal': 'timestamp',
            'showLegend': True, 'legendDisplay': 'floating', 'showXAxisLabels': True, 'showYAxisLabels': True,
            'sidebarDimension': 240,
        },
        'DiagnosticSummary!diag': {'topicToRender': '/diagnostics', 'minLevel': 0, 'pinnedIds': [],
                                   'hardwareIdFilter': '', 'sortByLevel': True},
        'Parameters!params': {'title': 'node parameters (<node>.<parameter>)'},
        'CallService!pause': {'serviceName': f'{plant}/pause', 'requestPayload': '{\n  "data": true\n}',
                              'buttonText': 'pause', 'layout': 'vertical', 'timeoutSeconds': 10},
        'CallService!resume': {'serviceName': f'{plant}/pause', 'requestPayload': '{\n  "data": false\n}',
                               'buttonText': 'resume', 'layout': 'vertical', 'timeoutSeconds': 10},
        'CallService!step': {'serviceName': f'{plant}/step', 'requestPayload': '{}', 'buttonText': 'step (paused)',
                             'layout': 'vertical', 'timeoutSeconds': 10},
        'CallService!reset': {'serviceName': f'{plant}/reset', 'requestPayload': '{}', 'buttonText': 'reset',
                              'layout': 'vertical', 'timeoutSeconds': 10},
    }
    tree = {
        'direction': 'row', 'splitPercentage': 55, 'first': '3D!scene',
        'second': {'direction': 'column', 'splitPercentage': 62,
                   'first': {'direction': 'column', 'first': 'Plot!joints', 'second': 'Plot!task'},
                   'second': {'direction': 'row', 'splitPercentage': 50,
                              'first': {'direction': 'column', 'first': 'DiagnosticSummary!diag',
                                        'second': 'Parameters!params'},
                              'second': {'direction': 'column',
                                         'first': {'direction': 'row', 'first': 'CallService!pause',
                                                   'second': 'CallService!resume'},
                                         'second': {'direction': 'row', 'first': 'CallService!step',
                                                    'second': 'CallService!reset'}}}},
    }
    return {'configById': cfg, 'globalVariables': {}, 'userNodes': {}, 'playbackConfig': {'speed': 1.0},
            'layout': tree}


def text(kind: str) -> str:
    return json.dumps(layout(kind), indent=2, ensure_ascii=False) + '\n'


def main():
    out = ROOT / 'docs' / 'foxglove'
    out.mkdir(exist_ok=True)
    for kind in SPECS:
        (out / f'{kind}.json').write_text(text(kind))
        print(f'wrote docs/foxglove/{kind}.json')


if __name__ == '__main__':
    main()
