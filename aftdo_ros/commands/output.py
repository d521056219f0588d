"""One convention for what the ``aftdo`` subcommands print.

* ``--json`` (:func:`add_json_flag`): the command's result as exactly one JSON
  document on one line of stdout (:func:`aftdo_ros.utils.print_json`: NaN/inf
  as ``null``, numpy values as numbers), nothing else on stdout; messages and
  progress go to stderr. Pipe it to ``jq`` or ``python -m json.tool`` to read it.
* ``--force`` (:func:`add_force_flag`): replace an existing output instead of
  refusing it.
* Progress (:func:`aftdo_ros.utils.progress_bar`): a tqdm bar on stderr, shown
  only when stderr is a terminal, so logs and CI output get no bar lines.
"""


def add_json_flag(parser, what: str = 'the result') -> None:
    """Add the common ``--json`` flag to ``parser``."""
    parser.add_argument('--json', action='store_true',
                        help=f'print {what} as one line of JSON on stdout')


def add_force_flag(parser, what: str = 'an existing output') -> None:
    """Add the common ``--force`` flag to ``parser``."""
    parser.add_argument('--force', action='store_true', help=f'replace {what}')
