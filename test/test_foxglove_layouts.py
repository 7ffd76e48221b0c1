"""docs/foxglove/<plant>.json (docs/scripts/foxglove_layouts.py): current, and every topic,
message field, joint and service a panel names exists for that plant."""
import importlib
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'docs' / 'scripts'))
import foxglove_layouts as fl  # noqa: E402


def _field_ok(type_name, fields):
    """Whether the message type has the field path (``a.b[2].c``)."""
    pkg, _, name = type_name.replace('/msg/', '/').partition('/')
    cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
    for part in fields:
        m = re.fullmatch(r'(\w+)(\[\d+\])?', part)
        types = cls.get_fields_and_field_types()
        if not m or m.group(1) not in types:
            return False
        t = types[m.group(1)]
        if m.group(2):
            if not t.startswith('sequence<') and '[' not in t:
                return False
            t = t[9:-1] if t.startswith('sequence<') else t.split('[')[0]
        if '/' in t:
            p, n = t.split('/')
            cls = getattr(importlib.import_module(f'{p}.msg'), n)
        else:
            cls = None
    return True


@pytest.mark.parametrize('kind', sorted(fl.SPECS))
def test_layout(kind):
    from admt_ros.core import graph, registry, scenario
    path = ROOT / 'docs' / 'foxglove' / f'{kind}.json'
    assert path.read_text() == fl.text(kind), 'stale: run docs/scripts/foxglove_layouts.py'
    lay = json.loads(path.read_text())
    g = graph.build(scenario.load(fl.SPECS[kind][0]))
    topics = dict(g.topics)
    topics[f'{g.ns}/frame_transforms'] = ('foxglove.FrameTransforms', 'view')
    cfg = lay['configById']
    for t in cfg['3D!scene']['topics']:
        assert t in topics, t
    names = registry.plant_class(kind)().joint_names
    for pid in ('Plot!joints', 'Plot!task'):
        for p in cfg[pid]['paths']:
            topic = next(t for t in sorted(topics, key=len, reverse=True) if p['value'].startswith(t + '.'))
            fields = p['value'][len(topic) + 1:].split('.')
            assert _field_ok(topics[topic][0], fields), p['value']
            assert re.search(r'\[(m|rad|N|m/s²)\]', p['label']), p['label']     # units on every line
            m = re.fullmatch(r'position\[(\d+)\]', '.'.join(fields))
            if topic.endswith('/joint_states'):
                assert p['label'].startswith(names[int(m.group(1))] + ' ')
    plant = g.plant.fqn
    for pid, c in cfg.items():
        if pid.startswith('CallService!'):
            assert c['serviceName'] in (f'{plant}/pause', f'{plant}/step', f'{plant}/reset'), c
            json.loads(c['requestPayload'])

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(lay['layout'])) == sorted(cfg)      # every panel placed once
