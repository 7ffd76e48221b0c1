"""The real ROS 2 command-line tools (ros2 launch/run/param/service/topic) on a colcon build of
admt_ros, for the tests that claim those tools work (test_ros2_tools.py, test_docs.py).

``Workspace`` holds one ``colcon build --symlink-install`` of this checkout in a temporary folder
(the session fixture ``ros2_ws`` in conftest.py builds it once) and the environment its
``install/setup.bash`` gives, with the venv's prefix on AMENT_PREFIX_PATH as
``../shared/ros2-tools/env.sh`` adds it. A symlink install runs this checkout's sources, so the
numba kernels cached beside them serve these runs too (a copying install compiles them again:
docs/guide/ros.md, "First start"). Every process gets the ROS domain of the test (lock-file pool)
and localhost discovery; ``ros2`` verbs that can run without the daemon get ``--no-daemon``, so
no daemon is left behind and none serves two domains.
"""
from __future__ import annotations

import contextlib
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

GUIDE = REPO / 'docs' / 'guide' / 'ros.md'
GUIDE_SECTION = '## With ROS 2 Jazzy'


def guide_commands() -> list:
    """The command lines of the ```bash blocks in docs/guide/ros.md's "With ROS 2 Jazzy" section
    (every one is run by a test: test_ros2_tools.py::test_every_command_of_the_ros_guide_is_run)."""
    text = GUIDE.read_text()
    sec = text[text.index(GUIDE_SECTION):]
    sec = sec[:sec.index('\n## ', 1)]
    out, block = [], False
    for line in sec.splitlines():
        if line.startswith('```'):
            block = not block and line.strip() == '```bash'
            continue
        if block and line.strip() and not line.lstrip().startswith('#'):
            out.append(line.strip())
    return out


def guide(prefix: str) -> str:
    """The one command of the guide's section that starts with ``prefix``."""
    found = [c for c in guide_commands() if c.startswith(prefix)]
    assert len(found) == 1, f'{len(found)} commands of docs/guide/ros.md start with {prefix!r}: {found}'
    return found[0]


#: verbs whose ros2cli implementation takes --no-daemon
NO_DAEMON = {('param', 'dump'), ('param', 'get'), ('param', 'set'), ('param', 'list'), ('param', 'describe'),
             ('param', 'load'), ('node', 'list'), ('node', 'info'), ('topic', 'list'), ('topic', 'info'),
             ('topic', 'echo'), ('service', 'list'), ('service', 'type')}


def tools_missing() -> str | None:
    """Why the ROS 2 tools cannot be tested here (None: they can)."""
    path = os.pathsep.join([str(BIN), os.environ.get('PATH', '')])
    if shutil.which('ros2', path=path) is None:
        return 'no ros2 command (ros2cli; `make test` installs it from ../shared/ros2-tools, a ROS 2 install has it)'
    try:
        import launch_ros  # noqa: F401
        import ros2launch  # noqa: F401
    except ImportError as exc:
        return f'ros2 launch is not installed ({exc.name} missing)'
    if shutil.which('colcon', path=path) is None:
        return 'no colcon command (requirements-test.txt)'
    return None


def with_no_daemon(argv: list) -> list:
    """``ros2 VERB SUB ...`` with --no-daemon inserted where ros2cli accepts it."""
    if len(argv) >= 3 and argv[0] == 'ros2' and (argv[1], argv[2]) in NO_DAEMON and '--no-daemon' not in argv:
        return argv[:3] + ['--no-daemon'] + argv[3:]
    return argv


class Workspace:
    def __init__(self, root: Path):
        self.root = Path(root)
        self.install = self.root / 'install'
        self.build_s = None
        self.env = None

    def build(self):
        """The guide's build: this checkout as src/admt_ros of a workspace in ``root``, its
        `colcon build` (about 2 s of CPU), then the environment of its `source install/setup.bash`."""
        path = os.pathsep.join([str(BIN), os.environ.get('PATH', '')])
        env = dict(os.environ, PATH=path)
        (self.root / 'src').mkdir(exist_ok=True)
        (self.root / 'src' / 'admt_ros').symlink_to(REPO, target_is_directory=True)
        cmd = shlex.split(guide('colcon build'))
        cmd[0] = shutil.which('colcon', path=path)
        t0 = time.monotonic()
        r = subprocess.run(cmd, env=env, cwd=self.root, capture_output=True, text=True, timeout=300)
        self.build_s = time.monotonic() - t0
        if r.returncode:
            raise RuntimeError(f'colcon build failed ({r.returncode}): {r.stdout[-2000:]}{r.stderr[-2000:]}')
        # the environment of `source install/setup.bash` (what a ROS user does next)
        src = guide('source ')
        assert src == 'source install/setup.bash', src
        out = subprocess.run(['bash', '-c', f'{src} >/dev/null && env -0'], cwd=self.root,
                             env=env, capture_output=True, timeout=60, check=True).stdout
        e = dict(kv.split('=', 1) for kv in out.decode().split('\0') if '=' in kv)
        venv = str(BIN.parent)
        e['AMENT_PREFIX_PATH'] = os.pathsep.join([e.get('AMENT_PREFIX_PATH', ''), venv]).strip(os.pathsep)
        from admt_ros.harness import dds_env
        e.update(dds_env(), PYTHONUNBUFFERED='1', ADMT_ROS2_TEST_WS=str(self.root))
        e.pop('ROS_DOMAIN_ID', None)
        self.env = e
        return self

    def daemons(self) -> list:
        """pids of ros2 daemons started from this workspace's environment (a verb run without
        --no-daemon spawns one, which outlives the test): there should be none."""
        found = []
        marker = f'ADMT_ROS2_TEST_WS={self.root}'.encode()
        for d in Path('/proc').iterdir():
            if not d.name.isdigit():
                continue
            try:
                if b'ros2cli.daemon' in (d / 'cmdline').read_bytes() and marker in (d / 'environ').read_bytes():
                    found.append(int(d.name))
            except OSError:
                continue
        return found

    def environ(self, domain: int | None, **extra) -> dict:
        """The workspace's environment on ROS domain ``domain`` (None: no ROS_DOMAIN_ID, for
        `admt-ros run`, which then takes a free domain of the pool itself)."""
        e = dict(self.env, **extra)
        if domain is not None:
            e['ROS_DOMAIN_ID'] = str(domain)
        return e

    def argv(self, cmd) -> list:
        argv = shlex.split(cmd) if isinstance(cmd, str) else list(cmd)
        return with_no_daemon(argv)

    def run(self, cmd, domain: int, timeout: float = 60, check: bool = True, cwd=None) -> subprocess.CompletedProcess:
        """Run a command to its end in ``cwd`` (default: the workspace), stdout and stderr together
        in ``.stdout``; ``CMD > FILE`` writes stdout (only) to FILE, as the shell would."""
        out = None
        if isinstance(cmd, str) and ' > ' in cmd:
            cmd, out = cmd.split(' > ')
        cwd = Path(cwd or self.root)
        r = subprocess.run(self.argv(cmd), env=self.environ(domain), cwd=cwd, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE if out else subprocess.STDOUT, text=True, timeout=timeout,
                           stdin=subprocess.DEVNULL)
        if check and r.returncode != 0:
            raise AssertionError(f'{cmd!r} exited {r.returncode}:\n{r.stdout[-3000:]}{r.stderr or ""}')
        if out:
            (cwd / out.strip()).write_text(r.stdout)
        return r

    def start(self, cmd, domain: int | None, log: Path, cwd=None) -> 'Proc':
        """Start a long-running command (its own process group), output to ``log``, with SIGINT at
        its default disposition, as in a terminal: a suite started in the background of a
        non-interactive shell (``make test &``) passes SIGINT down ignored, and a test's Ctrl-C
        (``sigint``) would then say nothing about the command."""
        f = open(log, 'w+')
        p = subprocess.Popen(self.argv(cmd), env=self.environ(domain), cwd=cwd or self.root, stdout=f,
                             stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
                             preexec_fn=_default_sigint)
        return Proc(p, f)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Proc:
    """A started command and its log."""

    def __init__(self, popen, log):
        self.p = popen
        self.log = log

    @property
    def pid(self):
        return self.p.pid

    def text(self) -> str:
        if not self.log.closed:
            self.log.flush()
        with open(self.log.name) as f:
            return f.read()

    def wait_for(self, pattern: str, timeout: float = 60) -> re.Match:
        """Until the log matches ``pattern`` (regex); AssertionError with the log's tail if the
        process ends first or the bound passes."""
        end = time.monotonic() + timeout
        while True:
            m = re.search(pattern, self.text())
            if m:
                return m
            if self.p.poll() is not None or time.monotonic() > end:
                raise AssertionError(f'no {pattern!r} in the output (exit {self.p.poll()}):\n{self.text()[-3000:]}')
            time.sleep(0.05)

    def wait(self, timeout: float = 60) -> int:
        try:
            return self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'still running after {timeout} s:\n{self.text()[-3000:]}') from None

    def sigint(self, group: bool = False):
        """SIGINT to the command, or (``group``) to its process group, as Ctrl-C in a terminal
        does: `ros2 run` does not forward a SIGINT to the node it started, which gets its own."""
        if self.p.poll() is None:
            if group:
                os.killpg(self.p.pid, signal.SIGINT)
            else:
                self.p.send_signal(signal.SIGINT)

    def stop(self):
        """SIGINT, then SIGKILL of its process group if it does not end (teardown)."""
        if self.p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait()
        self.log.close()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                        # a zombie (ended, not yet reaped by its parent) is not running
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False
    return True


def launched_pids(text: str) -> dict:
    """{launch process name: pid} from ros2 launch's 'process started with pid [N]' lines."""
    return {m.group(1): int(m.group(2)) for m in re.finditer(r'\[INFO\] \[([\w.-]+)\]: process started with pid \[(\d+)\]',
                                                            text)}
