# Every section present, some empty (gr1c reads an empty SYSGOAL as []<>True).
ENV: ;
SYS: s;
ENVINIT: ;
ENVTRANS: ;
ENVGOAL: ;
SYSINIT: ;
SYSTRANS: [](s -> !s') & [](!s -> s');
SYSGOAL: ;
