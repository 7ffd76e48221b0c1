"""Print the Markdown parameter tables of every node (for the README).

    .venv/bin/python docs/scripts/param_tables.py [kind ...]
"""
import sys

from admt_ros.core import registry
from admt_ros.core.params import markdown_table


def main(kinds):
    from admt_ros.core.node_params import PLANT_NODE_PARAMS as NODE_PARAMS
    if not kinds or 'plant_node' in kinds:
        print('#### Every plant node\n')
        print(markdown_table(NODE_PARAMS) + '\n')
    for kind in registry.PLANTS:
        if kinds and kind not in kinds:
            continue
        try:
            cls = registry.plant_class(kind)
        except Exception as exc:  # noqa: BLE001
            print(f'<!-- {kind}: {exc} -->')
            continue
        print(f'#### `{kind}_plant`\n')
        print(markdown_table(cls.PARAMS) + '\n')
        for rk, path in getattr(cls, 'REFERENCES', {}).items():
            rcls = registry.reference_class(kind, rk)
            print(f'Reference `{rk}` (controller parameters `reference.<name>`):\n')
            print(markdown_table(rcls.PARAMS) + '\n')
    for kind in registry.CONTROLLERS:
        if kinds and kind not in kinds:
            continue
        try:
            cls = registry.controller_class(kind)
        except Exception as exc:  # noqa: BLE001
            print(f'<!-- {kind}: {exc} -->')
            continue
        print(f'#### `{kind}_controller`\n')
        print(markdown_table(cls.PARAMS) + '\n')


if __name__ == '__main__':
    main(sys.argv[1:])
