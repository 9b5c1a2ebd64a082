"""The command line (typer): each module parses a command's options, calls the library and
renders the result (tables on a terminal, JSON/CSV when piped); it holds no engine. The command
table and the shared option declarations are :mod:`.commands` (read by typer and by the start-up
fast path, :mod:`.fast`); errors become one line and an exit code in :mod:`.common`. The top
layer: nothing below imports it."""
