"""What the tests share, by what it helps with; tests import from the module they need
(``from helpers.cli import run_cli``), never from another test file.

- :mod:`helpers.cli` the CLI as a subprocess, the live recorder
- :mod:`helpers.takes` input files of every format, takes made in memory, rosbags' reading
- :mod:`helpers.derived` derived files made by hand
- :mod:`helpers.rerun` reading back an ``.rrd`` with Rerun's own tools
- :mod:`helpers.browser` headless Chromium through selenium
- :mod:`helpers.fuzz` the fuzz suite's strategies, rewritten MCAP files, every untrusted reader
"""
