"""What the local backend's forkserver imports before it forks any worker (its preload;
``trials.batch.local``); nothing else imports this module. It lies outside ``trials.batch``,
whose ``__init__`` imports the trial code (and so PyBullet) before this module could run.

It imports PyBullet without its banner (``trials.pybullet_banner``) and the trial code once
for every worker, and ignores SIGINT in the forkserver before
``multiprocessing`` records the forkserver's signal handlers, which each forked worker gets
back: a worker then ignores Ctrl-C from its first instruction, not only once ``_worker``
runs. (A Ctrl-C that reached a worker while it was still starting raised KeyboardInterrupt
in it and printed a traceback; the driver kills its workers itself on Ctrl-C.) A worker
forked just as the driver stops finds its trial's pipe closed; its ``EOFError`` is not printed
(``trials.batch.local.driver_gone_hook``).
"""

import signal
import sys

from trials.pybullet_banner import import_pybullet_quietly

import_pybullet_quietly()  # before the trial code imports it: no banner from the batch

import trials.batch.task  # noqa: E402, F401  (imported here so that every fork has it)
from trials.batch.local import driver_gone_hook  # noqa: E402

signal.signal(signal.SIGINT, signal.SIG_IGN)
sys.excepthook = driver_gone_hook  # a worker forked as the driver stops ends quietly
