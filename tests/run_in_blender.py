"""Runs the pytest suite inside a real Blender (the real ``bpy``, Blender's own Python).

    blender --background --factory-startup --python-exit-code 1 \\
        --python tests/run_in_blender.py -- [pytest args]

The arguments after ``--`` go to pytest (default: ``-q tests``); paths in them are relative to
the repository root, which is the working folder of the run. Blender exits with pytest's exit
code, so any failure, error or usage problem, and also "no tests collected" (5), is non-zero.
``make test-blender`` runs it through ``$(BLENDER)`` (by default the Debian 13 Blender of
``../shared/tools/real-blender``), with HOME and BLENDER_USER_RESOURCES in a temporary folder.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ARGS = ["-q", "tests"]


def pytest_args(argv):
    """The arguments after Blender's ``--``, or the default ones."""
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    return args or list(DEFAULT_ARGS)


class BlenderReport:
    """A pytest plugin: one line at the start (also with -q) naming the Blender, Python, numpy
    and pytest that run the tests, and the ini file and rootdir pytest found."""

    @staticmethod
    def pytest_sessionstart(session):
        import bpy
        import pytest
        try:
            import numpy
            numpy_version = numpy.__version__
        except ImportError:
            numpy_version = "missing"
        config = session.config
        line = (f"run_in_blender: Blender {bpy.app.version_string} ({bpy.app.binary_path or '?'}), "
                f"Python {sys.version.split()[0]}, numpy {numpy_version}, pytest {pytest.__version__}; "
                f"rootdir {config.rootpath}, inifile {config.inipath}")
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(line)
        else:
            print(line)


def main():
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    os.chdir(ROOT)                     # pytest finds pytest.ini here (rootdir, testpaths, addopts)
    try:
        import pytest
    except ImportError:
        print("run_in_blender: pytest is not importable from Blender's Python "
              f"({sys.executable}, {sys.version.split()[0]})", file=sys.stderr)
        return 4
    code = int(pytest.main(pytest_args(sys.argv), plugins=[BlenderReport()]))
    if code == 5:
        print("run_in_blender: pytest collected no tests: failing", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    return code


if __name__ == "__main__":
    # A SystemExit from a --python script ends Blender with that status.
    sys.exit(main())
