import os
import subprocess
import sys

from vidreward import runtime


def test_allocator_keeps_freed_memory_here_and_in_child_processes(monkeypatch):
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "268435456")  # a user's own value is kept
    assert runtime.keep_freed_memory() is sys.platform.startswith("linux")  # glibc takes both settings
    assert os.environ["MALLOC_MMAP_THRESHOLD_"] == str(runtime.MMAP_THRESHOLD)
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "268435456"
    child = subprocess.run([sys.executable, "-c", "import os; print(os.environ['MALLOC_MMAP_THRESHOLD_'])"],
                           capture_output=True, text=True, check=True)  # fmt: skip
    assert child.stdout.strip() == str(runtime.MMAP_THRESHOLD)


def test_unusable_allocator_values_fall_back_to_the_defaults(monkeypatch):
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "lots")
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", str(2**40))
    assert runtime._env_int("MALLOC_MMAP_THRESHOLD_", 7) == 7
    assert runtime._env_int("MALLOC_TRIM_THRESHOLD_", 9) == 9
    runtime.keep_freed_memory()  # does not raise
