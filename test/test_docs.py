"""Documentation links resolve inside the repository (a fresh clone has nothing else).

Checks every relative Markdown link ``[text](target)`` in ``README.md`` and
``docs/*.md`` (file and ``#anchor``), every ``docs/<page>.md`` or
``docs/<page>.md#anchor`` reference and every other ``*.md`` file named in the
package, tests, config and README, and that no file points outside the
repository (the design notes and the paper the project started from are not
part of it: the paper is cited by title in docs/README.md#references).
"""
from pathlib import Path
import re

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / 'docs'

_LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)\)')
_DOC_REF = re.compile(r'docs/([A-Za-z0-9_\-]+\.md)(#[a-z0-9_\-]+)?')
_FENCE = re.compile(r'^(```|~~~)')
_MD_NAME = re.compile(r'(?<![\w/.\-])((?:\.\./|\./)?[\w\-/.]*[\w\-]\.md)\b')
# Files the tools write at run time (not part of the repository).
GENERATED_MD = ('report.md',)
# Paths that would leave a clone: the design folder and the paper beside it.
OUTSIDE = ('../' + 'shared', 'shared/' + 'design', 'shared/' + 'paper')


def markdown_files():
    """README.md and every page under docs/."""
    return [ROOT / 'README.md'] + sorted(DOCS.glob('*.md'))


def source_files():
    """Files that may cite the documentation: package, tests, config, launch, README."""
    out = [ROOT / 'README.md', ROOT / 'setup.py', ROOT / 'package.xml']
    for folder, pattern in (('aftdo_ros', '*.py'), ('test', '*.py'), ('config', '*.yaml'),
                            ('launch', '*.py'), ('scripts', '*'), ('docs', '*.md')):
        out += [p for p in sorted((ROOT / folder).rglob(pattern)) if p.is_file()]
    return [p for p in out if p.exists() and '__pycache__' not in p.parts]


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading text."""
    text = heading.strip().lower().replace('`', '')
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def anchors(path: Path) -> set:
    """Anchors of the headings of a Markdown file (outside code fences)."""
    found = set()
    fenced = False
    for line in path.read_text(encoding='utf-8').splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced and line.startswith('#'):
            title = line.lstrip('#')
            if title.startswith(' '):
                found.add(slug(title))
    return found


def links(path: Path):
    """Relative link targets of a Markdown file, outside code fences and spans."""
    fenced = False
    for line in path.read_text(encoding='utf-8').splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if fenced or line.startswith('    '):
            continue
        for target in _LINK.findall(re.sub(r'`[^`]*`', '', line)):
            if not re.match(r'^[a-z][a-z0-9+.\-]*:', target):
                yield target


def check_target(base: Path, target: str) -> str:
    """Empty string if ``target`` (relative to ``base``'s folder) resolves, else why not."""
    file_part, _, anchor = target.partition('#')
    dest = (base.parent / file_part).resolve() if file_part else base
    try:
        dest.relative_to(ROOT)
    except ValueError:
        return f'{target}: outside the repository'
    if not dest.exists():
        return f'{target}: no such file'
    if anchor and dest.suffix == '.md' and anchor not in anchors(dest):
        return f'{target}: no heading #{anchor} in {dest.relative_to(ROOT)}'
    return ''


def test_docs_index_lists_every_page():
    index = (DOCS / 'README.md').read_text(encoding='utf-8')
    missing = [p.name for p in DOCS.glob('*.md')
               if p.name != 'README.md' and f']({p.name})' not in index]
    assert not missing, f'docs/README.md does not link {missing}'


def test_markdown_links_resolve():
    bad = []
    for md in markdown_files():
        for target in links(md):
            why = check_target(md, target)
            if why:
                bad.append(f'{md.relative_to(ROOT)}: {why}')
    assert not bad, '\n'.join(bad)


def test_docs_references_resolve():
    bad = []
    for path in source_files():
        text = path.read_text(encoding='utf-8', errors='replace')
        for page, anchor in _DOC_REF.findall(text):
            why = check_target(DOCS / 'README.md', page + anchor)
            if why:
                bad.append(f'{path.relative_to(ROOT)}: docs/{why}')
    assert not bad, '\n'.join(bad)


def test_anchor_slugs():
    assert slug(' Rotor model and layouts') == 'rotor-model-and-layouts'
    assert slug(' Frames, `odom` and REP 105') == 'frames-odom-and-rep-105'
    assert check_target(DOCS / 'README.md', 'physics.md#no-such-heading')
    assert check_target(DOCS / 'README.md', '../../elsewhere.md')
    assert check_target(DOCS / 'README.md', 'physics.md#frames') == ''


def test_recording_qos_table_matches_topics():
    """docs/recording.md's QoS table: one row per class of topics.py, its profile, and the
    topics of every class but ``stream`` (described as the rate topics)."""
    from aftdo_ros import topics
    rows = {}
    for line in (DOCS / 'recording.md').read_text(encoding='utf-8').splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 5 and cells[0] in topics.QOS_TABLE:
            rows[cells[0]] = cells
    assert set(rows) == set(topics.QOS_TABLE)
    for cls, (reliability, depth, durability) in topics.QOS_TABLE.items():
        cells = rows[cls]
        assert cells[2:] == [reliability, f'keep last {depth}',
                             durability.replace('_', ' ')], cls
        if cls != 'stream':
            named = set(re.findall(r'`([^`]+)`', cells[1]))
            assert named == {t.name for t in topics.TOPICS if t.qos == cls}, cls


_REPO_PATH = re.compile(r'(?<![\w/.\-])((?:aftdo_ros|config|test|launch|scripts)/[\w./\-]*[\w\-])')


def test_repository_paths_in_docs_exist():
    """Paths like ``aftdo_ros/core/plant/rotors.py`` named in README.md and docs/ exist."""
    bad = []
    for md in markdown_files():
        for n, line in enumerate(md.read_text(encoding='utf-8').splitlines(), 1):
            for name in _REPO_PATH.findall(line):
                if not (ROOT / name).exists():
                    bad.append(f'{md.relative_to(ROOT)}:{n}: {name}')
    assert not bad, '\n'.join(bad)


def _cited_files():
    """Source files except this one (it names bad paths on purpose)."""
    return [p for p in source_files() if p.resolve() != Path(__file__).resolve()]


def test_no_reference_outside_repository():
    bad = []
    for path in _cited_files():
        for n, line in enumerate(path.read_text(encoding='utf-8', errors='replace')
                                 .splitlines(), 1):
            if any(o in line for o in OUTSIDE):
                bad.append(f'{path.relative_to(ROOT)}:{n}: {line.strip()}')
    assert not bad, '\n'.join(bad)


def test_named_markdown_files_exist():
    """``X.md`` named anywhere resolves from the repository root, docs/ or the file's folder."""
    bad = []
    for path in _cited_files():
        text = path.read_text(encoding='utf-8', errors='replace')
        for name in sorted(set(_MD_NAME.findall(text))):
            if Path(name).name in GENERATED_MD:
                continue
            if not any((base / name).exists() for base in (ROOT, DOCS, path.parent)):
                bad.append(f'{path.relative_to(ROOT)}: {name}')
    assert not bad, '\n'.join(bad)


# ----------------------------------------------------------------- README structure

README_MAX_LINES = 200
#: the two set-up commands, exactly (the second is what .ci/run runs)
SETUP_MAIN = ('bash scripts/setup.sh && .venv/bin/aftdo compare config/scenarios/paper_b.yaml '
              '--controllers aftdo,smc,adrc --out results/paper_b --force')
SETUP_TESTS = 'bash scripts/setup.sh && bash scripts/test.sh'


def _readme():
    return (ROOT / 'README.md').read_text(encoding='utf-8')


def _sections(text):
    """``[(heading, body)]`` of the ``## `` sections, in order."""
    out = []
    for block in re.split(r'^## ', text, flags=re.M)[1:]:
        head, _, body = block.partition('\n')
        out.append((head.strip(), body))
    return out


def test_readme_is_a_short_tour():
    text = _readme()
    assert len(text.splitlines()) <= README_MAX_LINES, len(text.splitlines())
    heads = [h for h, _ in _sections(text)]
    order = ['Set-up: two commands', 'A five-minute tour', 'Frames and units', 'Commands',
             'On a full ROS 2 install', 'Documentation']
    assert [h for h in heads if h in order] == order, heads
    # what it is: at most five lines of prose before the first section
    intro = text.split('\n## ', 1)[0].splitlines()
    assert intro[0] == '# aftdo_ros'
    assert 1 <= len([line for line in intro[1:] if line.strip()]) <= 5


def test_readme_setup_commands_are_the_two_commands():
    body = dict(_sections(_readme()))['Set-up: two commands']
    commands = [line.strip() for line in body.splitlines() if line.startswith('    ')]
    assert commands == [SETUP_MAIN, SETUP_TESTS]
    ci = (ROOT / '.ci' / 'run').read_text()
    assert SETUP_TESTS in ci


def test_readme_tour_flies_faults_views_and_reports():
    body = dict(_sections(_readme()))['A five-minute tour']
    cmds = [line.strip() for line in body.splitlines() if line.startswith('    .venv/bin/')]
    run = next(c for c in cmds if c.startswith('.venv/bin/aftdo run '))
    out = run.split('--out ')[1].split()[0]
    assert f'.venv/bin/aftdo fault --run {out} motor --index 1 --efficiency' in body
    assert f'.venv/bin/aftdo report {out}/bag' in body
    assert 'Foxglove' in body and 'PlotJuggler' in body
    assert f'{out}/bag/bag_0.mcap' in body and 'config/foxglove/aftdo.json' in body
    # the first line it shows is the one `aftdo run` prints
    from aftdo_ros.commands.run import first_line
    shown = next(line.strip() for line in body.splitlines()
                 if line.strip().startswith('aftdo run: ROS_DOMAIN_ID='))
    assert shown == first_line(57, '', 'paper_b', 'aftdo', 'realtime', 'shared', out)
    # and the commands parse as the CLI defines them
    import shlex
    from aftdo_ros.cli import build_parser
    parser = build_parser()
    for c in cmds:
        parser.parse_args(shlex.split(c, comments=True)[1:])


def test_readme_frames_box():
    body = dict(_sections(_readme()))['Frames and units']
    for needle in ('ENU', 'FLU', 'REP 103', 'REP 105', 'odom', 'base_link', 'NED', 'FRD',
                   'PX4', 'rad/s', 'x y z w'):
        assert needle in body, needle
    box = [line for line in body.splitlines() if line.startswith('    |')]
    assert box and len({len(line) for line in box}) == 1     # a drawn box, aligned


def test_readme_lists_every_command_and_the_ros2_tools():
    from aftdo_ros.cli import COMMANDS
    sections = dict(_sections(_readme()))
    cmds = sections['Commands']
    for name in COMMANDS:
        assert f'    aftdo {name} ' in cmds, name
    assert '| code | meaning |' in cmds
    ros = sections['On a full ROS 2 install']
    for needle in ('colcon build', 'ros2 run aftdo_ros', 'ros2 launch aftdo_ros aftdo.launch.py',
                   'ros2 bag record', 'params_file:=', 'rosdep install'):
        assert needle in ros, needle


def test_readme_has_no_results_or_layout_and_links_them():
    text = _readme()
    assert '## Layout' not in text and 'aftdo_ros/core/plant/ ' not in text
    assert '| paper_b, 10 seeds |' not in text       # results live in docs/results.md
    assert '| benchmark | figure | target |' not in text
    docs = dict(_sections(text))['Documentation']
    for page in ('docs/results.md', 'docs/README.md', 'docs/internals.md'):
        assert f']({page})' in docs, page
    assert '## Layout' in (DOCS / 'internals.md').read_text()


def test_results_page_holds_the_moved_tables():
    """docs/results.md: the paper_b table over 10 seeds, motor loss, the test-suite runs and
    the benchmark table (the README's former results sections)."""
    text = (DOCS / 'results.md').read_text(encoding='utf-8')
    assert '| paper_b, 10 seeds | overshoot % |' in text
    assert '| AFTDO-FTC |' in text and '| PID |' in text
    assert '| benchmark | figure | target |' in text
    for bench in ('plant', 'sim', 'campaign', 'recorder', 'graph'):
        assert f'| `{bench}` |' in text, bench
    assert 'Scenario A (`paper_a`' in text and 'fresh-clone runs' in text
