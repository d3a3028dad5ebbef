"""
Sample a monitor's memory from inside it, for bench/soak.py (imported at start by ``site``).

Active only in a process whose command line names ``monitor_node`` and with ``MEMWATCH`` set
to a file: a daemon thread appends, every ``MEMWATCH_EVERY_S`` (60 s), a JSON line with the
seconds since start, the resident set [MB], glibc malloc's bytes in use [MB]
(``mallinfo2().uordblks``, every arena) and Python's allocated memory blocks
(``sys.getallocatedblocks()``). A leak of Python objects grows the blocks; one in C or C++
grows malloc's bytes in use; a resident set that grows with neither is the allocators' free
space (fragmentation).
"""
import os

if os.environ.get("MEMWATCH") and "monitor_node" in open("/proc/self/cmdline").read():
    import ctypes
    import json
    import sys
    import threading
    import time

    class _MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
            "fordblks", "keepcost")]

    def _watch(path: str, every_s: float) -> None:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _MallInfo2
        page = os.sysconf("SC_PAGE_SIZE")
        t0 = time.monotonic()
        while True:
            time.sleep(every_s)
            with open("/proc/self/statm", encoding="ascii") as f:
                rss = int(f.read().split()[1]) * page
            line = {"t_s": round(time.monotonic() - t0, 1), "rss_mb": rss / 1e6,
                    "malloc_in_use_mb": libc.mallinfo2().uordblks / 1e6,
                    "python_blocks": sys.getallocatedblocks()}
            with open(path, "a", encoding="utf-8") as f:
                f.write(json.dumps(line) + "\n")

    threading.Thread(target=_watch, args=(os.environ["MEMWATCH"],
                                          float(os.environ.get("MEMWATCH_EVERY_S", "60"))),
                     daemon=True, name="memwatch").start()
