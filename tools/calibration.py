"""The machine's speed right now, printed beside every absolute benchmark figure.

The same fixed pure-Python loop as ``.ci/run`` and docs/benchmarks.md: 10^7 iterations of
``s += i``. Machines differ severalfold in speed, and so does one machine under load, so a
figure without it cannot be compared with another.
"""

import time


def calibration_s() -> float:
    """Seconds for a fixed 1e7-iteration pure-Python loop."""
    t = time.perf_counter()
    s = 0
    for i in range(10_000_000):
        s += i
    return time.perf_counter() - t


if __name__ == '__main__':
    print(f'{calibration_s():.2f} s')
