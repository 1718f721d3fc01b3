"""The CPUs' wake-up latency, held low while a node runs (Linux PM QoS,
``/dev/cpu_dma_latency``): the ``cpu_dma_latency`` parameter of both nodes.

Between two lock-step steps each node waits: the simulator for the command, the controller
for the next state. An idle CPU then enters an idle state, and the next step pays for it.
On a virtual machine a halted vCPU lets the host run other work on the core, and the step
comes back to cold caches. On this package's 2-vCPU KVM guest, the controller's step took
48 µs back to back and 93–232 µs after a 0.5 ms sleep (``bench/probes/cores.py``). A request
of 0 µs keeps idle CPUs in the kernel's polling idle state. That state ends as soon as a
thread is woken and gives way to any runnable thread, so this machine's own work loses
nothing. What it costs is power, and on a shared host the CPU time other guests could have
had. Real-time set-ups do the same (cyclictest, tuned's latency-performance profile).

The kernel holds a request while its file stays open and drops it when the process exits,
however it exits, so a node never leaves it behind. Opening the file needs root or write
access to it (a udev rule, for instance); without it the node warns once and runs as it would
with -1.
"""

from __future__ import annotations

import os
import struct

DEVICE = "/dev/cpu_dma_latency"
#: the parameter's value that requests nothing
NOT_REQUESTED = -1


class CpuLatencyRequest:
    """``microseconds`` as the CPUs' wake-up latency while this object is open (OSError when
    ``device`` cannot be opened for writing)."""

    def __init__(self, microseconds: int, device: str = DEVICE) -> None:
        self._fd: int | None = os.open(device, os.O_WRONLY)
        os.write(self._fd, struct.pack("i", int(microseconds)))  # the kernel's binary form

    def close(self) -> None:
        """Give the request up (also done by the process's exit)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def hold_cpu_latency(logger, microseconds: int, device: str = DEVICE) -> CpuLatencyRequest | None:
    """The node's ``cpu_dma_latency`` request, said in its log; None, with a warning that
    says how to get it, for -1 or when the device cannot be written."""
    if microseconds == NOT_REQUESTED:
        logger.warning(
            "cpu_dma_latency is -1: idle CPUs may sleep between lock-step steps, which slows "
            "lock-step (run_scenarios and the launch file ask for 0); set cpu_dma_latency: 0 "
            f"where {device} is writable (root, or a udev rule)"
        )
        return None
    try:
        request = CpuLatencyRequest(microseconds, device)
    except OSError as error:
        logger.warning(
            f"cpu_dma_latency = {microseconds}: cannot write {device} ({error.strerror}); "
            "idle CPUs may sleep between steps, which slows lock-step. Run as root, give the "
            "user write access to it, or set cpu_dma_latency: -1"
        )
        return None
    logger.info(f"holding the CPUs' wake-up latency at {microseconds} µs ({device})")
    return request
