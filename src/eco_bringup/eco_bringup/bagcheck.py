"""Is the run's MCAP a finalised, readable rosbag2 file? (footer, summary, ros2 profile)"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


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
    preferred = run_dir / 'run.mcap'
    if preferred.is_file():
        return preferred
    others = sorted(run_dir.glob('*.mcap'))
    return others[0] if others else None


def check_mcap(path: Path, required_topics: tuple[str, ...] = ()) -> BagInfo:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    info = BagInfo(Path(path))
    try:
        with open(path, 'rb') as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            if header.profile != 'ros2':
                info.problems.append(f'profile is {header.profile!r}, not ros2')
            summary = reader.get_summary()
            if summary is None:
                info.problems.append('no summary section: the file was not finalised '
                                     '(the recorder did not close it)')
                return info
            stats = summary.statistics
            info.messages = stats.message_count if stats else 0
            for channel_id, channel in summary.channels.items():
                count = stats.channel_message_counts.get(channel_id, 0) if stats else 0
                info.topics[channel.topic] = info.topics.get(channel.topic, 0) + count
    except FileNotFoundError:
        info.problems.append('missing')
    except (McapError, OSError, ValueError, EOFError) as err:
        info.problems.append(f'not readable: {err}')
    for topic in required_topics:
        if not info.topics.get(topic):
            info.problems.append(f'no messages on {topic}')
    return info
