"""The check runner the independent-reader scripts share: each check is a named function
that raises on failure; the run ends with the line 'N passed, N failed'."""
import sys

results = []


def check(name, fn):
    try:
        fn()
        results.append((name, None))
        print(f"ok   {name}")
    except Exception as e:  # noqa: BLE001 - a check runner reports everything
        results.append((name, e))
        print(f"FAIL {name}: {e!r}")


def finish():
    """Prints the closing count and exits non-zero if any check failed."""
    failed = sum(1 for _, e in results if e is not None)
    print(f"{len(results) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)
