"""The `mjcyl` commands, one module each: its parser (`add`) and its handler (`run`) side by side;
`options` holds what several of them share, so a new option or command is one place."""

from mjcyl.commands import demo, evaluate, export, leaderboard, render, reproduce, robustness, run, score, train

COMMANDS = (
    demo,
    evaluate,
    render,
    run,
    export,
    reproduce,
    robustness,
    score,
    leaderboard,
    train,
)  # in `mjcyl --help`'s order
