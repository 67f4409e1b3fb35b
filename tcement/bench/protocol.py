"""What a case subprocess prints: its result as one line of JSON after this mark on stdout (so
Taichi's own messages around it do not matter). Its own module so that the runner and the
sections that start cases read it without importing each other."""

#: Marks the result line a case subprocess prints on stdout.
MARK = "BENCH_JSON "
