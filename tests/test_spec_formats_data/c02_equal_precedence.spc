# gr1c gives & and | one precedence level, left to right: c' | a' & b' is (c' | a') & b'.
# The system owns only c, so with the environment clearing b the spec is unrealizable; read
# with & binding tighter, c' | (a' & b'), the system would win by setting c.
ENV: a b;
SYS: c;
ENVINIT: True;
ENVTRANS: ;
ENVGOAL: ;
SYSINIT: True;
SYSTRANS: [](c' | a' & b');
SYSGOAL: ;
