# The environment may hold its door open for ever; the system must pass it infinitely often
# and may pass only when it is open... and never while it is open. Unrealizable.
ENV: open;
SYS: pass;
ENVINIT: open;
ENVTRANS: [](open -> open');
SYSINIT: !pass;
SYSTRANS: [](pass' -> open') & [](open' -> !pass');
SYSGOAL: []<>(pass);
