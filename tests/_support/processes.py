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


def descendants(pid: int) -> set[int]:
    """Every process below ``pid``: component processes are forked by the launcher's fork
    server, so they are its grandchildren."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        try:
            below = children(todo.pop())
        except FileNotFoundError:  # ended meanwhile
            continue
        todo.extend(below - found)
        found |= below
    return found


def process_name(pid: int) -> str | None:
    """``/proc/PID/comm``: forked component processes are named after their component."""
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except FileNotFoundError:
        return None
