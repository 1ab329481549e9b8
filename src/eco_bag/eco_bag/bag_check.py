"""Is a run's MCAP a finalised, readable rosbag2 file? (footer, summary, ros2 profile)

eco-run checks every run's bag with `check_mcap` after the recorder stopped (and after
`eco-bag recover` when it had to), before it evaluates.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from eco_bag.bag_reader import RunLoadError, bag_files, read_summary


@dataclass
class BagInfo:
    path: Path
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def find_bag(run_dir: Path) -> Path | None:
    """run.mcap, else the first file of the bag; None when the directory has none."""
    preferred = Path(run_dir) / 'run.mcap'
    if preferred.is_file():
        return preferred
    others = bag_files(run_dir)
    return others[0] if others else None


def check_mcap(path: Path, required_topics: tuple[str, ...] = ()) -> BagInfo:
    """The file's messages per topic, and what is wrong with it (nothing: `ok`)."""
    info = BagInfo(Path(path))
    try:
        summary = read_summary(path)
    except FileNotFoundError:
        info.problems.append('missing')
    except (RunLoadError, OSError) as err:
        info.problems.append(f'not readable: {err}')
    else:
        if summary.profile != 'ros2':
            info.problems.append(f'profile is {summary.profile!r}, not ros2')
        # a torn file's counts are those of its readable chunks (what a recovery keeps),
        # not 0: after a full disk eco-run said "0 messages" of a bag holding hundreds
        info.messages = summary.message_count
        info.topics = dict(summary.topic_counts)
        if not summary.complete:
            info.problems.append('no summary section: the file was not finalised '
                                 '(the recorder did not close it)')
            return info
    for topic in required_topics:
        if not info.topics.get(topic):
            info.problems.append(f'no messages on {topic}')
    return info
