"""The command line refuses bad values before anything starts (issue 19): one line naming the
flag and what it allows, the closest flag / command / study for a misspelt one, --version, and
a short connect timeout for an unreachable Dask scheduler."""
import socket

import pytest

from admt_ros import __version__, cli


def _fails(capsys, argv):
    """(exit status, stderr) of a command line argparse or the command refuses."""
    try:
        rc = cli.main(argv)
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, err.strip(), out


@pytest.mark.parametrize('argv, flag, allowed', [
    (['run', 'continuum_circle_smbsc', '--duration', '-1'], '--duration', '> 0 [s]'),
    (['run', 'continuum_circle_smbsc', '--duration', 'nan'], '--duration', '> 0 [s]'),
    (['run', 'continuum_circle_smbsc', '--dt', '0'], '--dt', '> 0 [s]'),
    (['run', 'continuum_circle_smbsc', '--domain-id', '999'], '--domain-id', '0..232'),
    (['run', 'continuum_circle_smbsc', '--dt', '2', '--duration', '1'], '--dt', 'must not exceed the duration'),
    (['sweep', 'train_sperling', '--out', 'x', '--workers', '0'], '--workers', '>= 1'),
    (['replay', 'bags/continuum_circle_fl', '--rate', '0'], '--rate', '> 0'),
    (['reproduce', 'continuum', '--duration', '-3'], '--duration', '> 0 [s]'),
    (['analyze', 'bags/continuum_circle_fl', '--window', '-1'], '--window', '>= 0'),
])
def test_bad_flag_values_are_one_line_naming_the_flag(capsys, argv, flag, allowed):
    rc, err, out = _fails(capsys, argv)
    assert rc == 2 and not out
    assert len(err.splitlines()) == 1, err
    assert f'argument {flag}:' in err and allowed in err, err


def test_misspelt_flag_command_and_study_name_the_closest(capsys):
    rc, err, _ = _fails(capsys, ['run', 'continuum_circle_smbsc', '--durration', '1'])
    assert rc == 2 and 'admt-ros run: error' in err and '--durration -> --duration' in err, err
    rc, err, _ = _fails(capsys, ['rnu', 'x'])
    assert rc == 2 and "did you mean 'run'" in err, err
    rc, err, _ = _fails(capsys, ['sweep', 'train_sperlin', '--out', 'x'])
    assert rc == 2 and 'argument STUDY' in err and 'closest: train_sperling' in err and 'study field' not in err, err


def test_version(capsys):
    rc, _, out = _fails(capsys, ['--version'])
    assert rc == 0 and out.startswith(f'admt-ros {__version__}')


def test_flag_errors_of_a_command_are_named_as_flags(capsys, tmp_path):
    rc, err, _ = _fails(capsys, ['sweep', 'train_sperling', '--workers', '2', '--scheduler', 'tcp://h:1',
                                 '--out', str(tmp_path)])
    assert rc == 2 and err.startswith('admt-ros sweep: error: argument --workers:') and 'study field' not in err, err


def test_unreachable_scheduler_fails_within_the_connect_timeout(capsys, tmp_path):
    pytest.importorskip('distributed')
    with socket.socket() as s:          # a port nobody listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    rc, err, _ = _fails(capsys, ['sweep', 'train_sperling', '--out', str(tmp_path / 'o'), '--no-progress',
                                 '--scheduler', f'tcp://127.0.0.1:{port}', '--connect-timeout', '0.5'])
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert 'argument --scheduler: cannot connect' in err and 'within 0.5 s' in err and '--connect-timeout' in err, err
