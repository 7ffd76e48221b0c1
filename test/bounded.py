"""Run a snippet of test code in a fresh interpreter and read its peak memory (shared by the bag
fault and hostile-input tests)."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bounded(code, tmp_path, env=None, timeout=60):
    """Run ``code`` (which fills the dict ``out``) in a fresh interpreter with test/ on its path;
    returns (its JSON output, peak RSS in MB). Fails on a non-zero exit or a traceback."""
    script = tmp_path / 'bounded.py'
    script.write_text(textwrap.dedent(f'''
        import json, sys
        sys.path.insert(0, {str(ROOT / 'test')!r})
        out = {{}}
        {textwrap.indent(textwrap.dedent(code), '        ').strip()}
        out['rss_mb'] = [int(ln.split()[1]) / 1024 for ln in open('/proc/self/status')
                         if ln.startswith('VmHWM:')][0]   # ru_maxrss would carry the parent's peak
        print(json.dumps(out))
    '''))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=timeout,
                       env={**os.environ, **(env or {})}, cwd=ROOT)
    assert p.returncode == 0 and 'Traceback' not in p.stderr, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    return out, out['rss_mb']
