"""A recorder in a child process, for the tests that kill it, signal it or limit its file."""

import os
import subprocess
import sys
import textwrap

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = 1_765_000_000_000_000_000

CHILD_PRELUDE = textwrap.dedent("""
    import json, os, sys, time
    sys.path.insert(0, {root!r})
    from std_msgs.msg import Float64
    from stickslip_ros.sessions.recorder import Recorder
    def out(**kw):
        print(json.dumps(kw), flush=True)
""")


def run_child(code, **kwargs):
    """Start ``code`` after the prelude (Recorder, Float64, out() printing JSON lines)."""
    env = dict(os.environ, PYTHONPATH=REPO_ROOT)
    return subprocess.Popen([sys.executable, '-c', CHILD_PRELUDE.format(root=REPO_ROOT) + code],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            **kwargs)
