"""Process helpers the tests share."""

from pathlib import Path


def children(pid: int) -> set[int]:
    """The child processes of ``pid`` (from /proc)."""
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found |= {int(child) for child in (task / "children").read_text().split()}
        except FileNotFoundError:  # a thread that just ended
            continue
    return found
