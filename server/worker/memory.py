"""What a process costs in memory, from Linux's ``/proc/<pid>/smaps_rollup``.

- RSS: every resident page it maps, shared or not (what ``top`` shows; sums over-count).
- PSS: each page divided by the number of processes mapping it (sums to the machine's use).
- USS: pages only it maps (private clean + private dirty): what one more session adds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ProcessMemory:
    rss_mb: float
    pss_mb: float
    uss_mb: float


def process_memory(pid: int) -> ProcessMemory | None:
    """The process's RSS, PSS and USS in MB (10^6 bytes); None where /proc cannot tell (not
    Linux, the process is gone, or it belongs to another user)."""
    try:
        text = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return None
    kib: dict[str, int] = {}
    for line in text.splitlines()[1:]:
        name, _, value = line.partition(":")
        parts = value.split()
        if len(parts) == 2 and parts[1] == "kB":
            kib[name.strip()] = int(parts[0])
    if "Rss" not in kib:
        return None

    def mb(*names: str) -> float:
        return round(sum(kib.get(name, 0) for name in names) * 1024 / 1e6, 1)

    return ProcessMemory(rss_mb=mb("Rss"), pss_mb=mb("Pss"),
                         uss_mb=mb("Private_Clean", "Private_Dirty"))
