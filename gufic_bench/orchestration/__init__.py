"""Many runs: serially, in lockstep batches or on a process pool, with progress, journalled into
a result directory and stopped cleanly by a signal."""
