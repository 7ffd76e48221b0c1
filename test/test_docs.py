"""README.md, docs/parameters.md and docs/scenarios.md are what docs/scripts/build_readme.py generates."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _build():
    spec = importlib.util.spec_from_file_location('build_readme', ROOT / 'docs' / 'scripts' / 'build_readme.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.build()


def test_generated_files_are_current():
    stale = [str(p.relative_to(ROOT)) for p, text in _build().items() if p.read_text() != text]
    assert not stale, f'{stale} out of date: run .venv/bin/python docs/scripts/build_readme.py'


def test_readme_is_a_landing_page():
    text = (ROOT / 'README.md').read_text()
    n = len(text.splitlines())
    assert 150 <= n <= 350, n
    assert 'make demo' in text and 'make test' in text
    for heading in ('## Nodes and topics', '## Documentation', 'Paper 1', 'Paper 5'):
        assert heading in text
    # every relative link and image points at a file that exists
    import re
    for target in re.findall(r'\]\(([^)#:]+)(?:#[^)]*)?\)', text) + re.findall(r'<img src="([^"]+)"', text):
        assert (ROOT / target).exists(), target


def test_every_readme_command_has_a_measured_wall_time():
    """docs/scripts/timings.py measured every command the README shows (or says why not): a
    command added to docs/readme/ without rerunning it fails here."""
    import json
    import sys
    sys.path.insert(0, str(ROOT / 'docs' / 'scripts'))
    import timings
    doc = json.loads((ROOT / 'docs' / 'timings.json').read_text())
    def measured(c):
        e = doc.get('commands', {}).get(c, {})
        return e.get('warm_s') is not None or e.get('cold_s') is not None
    missing = [c for c in timings.readme_commands()
               if c not in doc.get('not_timed', {}) and not timings.not_timed(c) and not measured(c)]
    assert not missing, f'no wall time for {missing}: run docs/scripts/timings.py --only ...'
