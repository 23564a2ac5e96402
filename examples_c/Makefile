# Build the C examples against the aero library.
#
#   cargo build --release          (at the repository root: target/release/libaero.{so,a})
#   make -C examples_c             every *.c here, linked to libaero.so with an rpath
#   make -C examples_c STATIC=1    the same, linked to libaero.a
#
# ROOT, LIBDIR and OUT (where the programs go) can be overridden.

ROOT   ?= ..
LIBDIR ?= $(ROOT)/target/release
OUT    ?= .
CC     ?= cc
CFLAGS ?= -std=c99 -O2 -g -Wall -Wextra -Wpedantic -Werror

CPPFLAGS += -I$(ROOT)/include
ifeq ($(STATIC),1)
LIBS = $(LIBDIR)/libaero.a -lpthread -ldl -lm
else
LIBS = -L$(LIBDIR) -Wl,-rpath,$(abspath $(LIBDIR)) -laero -lpthread -lm
endif

PROGRAMS := $(patsubst %.c,$(OUT)/%,$(wildcard *.c))

.PHONY: all clean
all: $(PROGRAMS)

$(OUT)/%: %.c $(ROOT)/include/aero.h
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) $< -o $@ $(LDFLAGS) $(LIBS)

clean:
	rm -f $(PROGRAMS)
