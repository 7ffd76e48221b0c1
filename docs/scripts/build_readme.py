"""Assemble README.md from docs/readme/*.md, the parameter specs and the scenarios.

    .venv/bin/python docs/scripts/build_readme.py

Everything between the GENERATED markers of README.md is rewritten; the head (the two
fresh-machine commands) stays as it is.
"""
import io
import re
from contextlib import redirect_stdout
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
ORDER = ['foundation', 'continuum', 'prr3', 'fourbar', 'synthesis', 'train', 'bag']
BEGIN, END = '<!-- BEGIN GENERATED SECTIONS -->', '<!-- END GENERATED SECTIONS -->'


def section(name):
    text = (ROOT / 'docs' / 'readme' / f'{name}.md').read_text()
    # links written relative to docs/readme/ -> relative to the repository root
    text = re.sub(r'\]\(\.\./\.\./', '](', text)
    text = re.sub(r'\]\(\.\./', '](docs/', text)
    return text.strip() + '\n'


def scenarios():
    rows = ['## Scenarios (`config/scenarios/`)', '',
            'Run any of them as a ROS graph with `admt-ros run NAME` (add `--record DIR` to record it); '
            '`admt_ros.core.scenario.run_batch(load(NAME))` runs the same objects without ROS.', '',
            '| scenario | plant | controller | reference | dt [s] | duration [s] | description |', '|---|---|---|---|---|---|---|']
    for p in sorted((ROOT / 'config' / 'scenarios').glob('*.yaml')):
        d = yaml.safe_load(p.read_text())
        t = d.get('time') or {}
        kind = lambda c: (c or {}).get('kind', '-') if isinstance(c, dict) else (c or '-')  # noqa: E731
        rows.append(f"| `{p.stem}` | {kind(d.get('plant'))} | {kind(d.get('controller'))} | {kind(d.get('reference'))} "
                    f"| {t.get('dt', 'default')} | {t.get('duration', '-')} | {d.get('description', '')} |")
    return '\n'.join(rows) + '\n'


def parameters():
    from docs_param_tables import main  # noqa: import from the sibling script
    buf = io.StringIO()
    with redirect_stdout(buf):
        main(['plant_node', 'continuum', 'smbsc', 'fl'])
    return ('## Parameters: plant node, continuum arm, SMBSC, FL\n\nThe other plants and laws list theirs in '
            'their sections above. Every parameter is declared with a descriptor (units, allowed values) and '
            'validated with a one-line error.\n\n' + buf.getvalue().replace('#### ', '### '))


def docs_index():
    rows = ['## Documentation', '']
    for p in sorted((ROOT / 'docs').glob('*.md')):
        first = next((ln.lstrip('# ').strip() for ln in p.read_text().splitlines() if ln.startswith('#')), p.stem)
        rows.append(f'- [docs/{p.name}](docs/{p.name}): {first}')
    rows += ['- `docs/scripts/`: the scripts behind the evidence tables', '',
             'Benchmarks: `make bench` runs every `bench/bench_*.py` (each prints one JSON object).', '']
    return '\n'.join(rows)


def main():
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    import importlib
    sys.modules['docs_param_tables'] = importlib.import_module('param_tables')
    parts = [section(n) for n in ORDER if (ROOT / 'docs' / 'readme' / f'{n}.md').exists()]
    parts += [scenarios(), parameters(), docs_index()]
    readme = (ROOT / 'README.md').read_text()
    head = readme[:readme.index(BEGIN) + len(BEGIN)]
    tail = readme[readme.index(END):]
    (ROOT / 'README.md').write_text(head + '\n' + '\n'.join(parts) + '\n' + tail)
    print(f'README.md: {len(parts)} sections')


if __name__ == '__main__':
    main()
