"""The `mjcyl` commands, one module each: its parser (`add`) and its handler (`run`) side by side;
`options` holds what several of them share, so a new option or command is one place."""

from mjcyl.commands import demo, evaluate, render, reproduce, robustness, train

COMMANDS = (demo, evaluate, render, reproduce, robustness, train)  # in `mjcyl --help`'s order
