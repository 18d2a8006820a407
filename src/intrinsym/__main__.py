try:  # a Ctrl-C while the command line loads: the same one line as later on
    from .cli import main
except KeyboardInterrupt:
    import sys

    print("intrinsym: interrupted; no output written", file=sys.stderr)
    raise SystemExit(130) from None

raise SystemExit(main())
