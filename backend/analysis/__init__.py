"""Pure analysis of measured data (flatness, ...): numbers in, plain dataclasses out, no I/O."""
