"""``ssmm view``: one self-contained HTML page that animates the machine from a log
(scene.py: what is drawn, as data; page.py: the page, three.js inlined; cli.py: the command)."""
