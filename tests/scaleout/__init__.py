"""Scale-out tests: real `vdlab serve` / `vdlab worker` processes on one database (and queue)."""
