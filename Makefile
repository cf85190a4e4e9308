# labeltool — `make demo` runs the main job, `make test` runs the tests (both set up everything).
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.labeltool-installed
DEMO ?= demo
OPENCV_HEADLESS := opencv-python-headless

export GRADIO_ANALYTICS_ENABLED := False
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
export YOLO_OFFLINE := 1

.PHONY: setup sysdeps demo lint test bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	# torch first: pip takes these from the local disk (a plain `torch` would download GBs)
	$(PIP) install -q torch==2.14.1 torchvision==0.29.1
	$(PIP) install -q -e '.[dev,yolo,bench]'
	# ultralytics pulls GUI OpenCV; keep the headless build as the one cv2
	$(PIP) uninstall -q -y opencv-python || true
	$(PIP) install -q --force-reinstall --no-deps "$$($(PIP) list --format=freeze | grep -i '^opencv-python-headless==' || echo $(OPENCV_HEADLESS))"
	touch $(STAMP)

setup: $(STAMP)

# Debian packages the browser tests and the PostgreSQL tests need (run as root).
sysdeps:
	@if [ ! -x /usr/bin/chromium ] || ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then \
	  echo "installing Debian packages: chromium postgresql"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	    chromium postgresql fonts-dejavu-core >/dev/null; \
	fi

demo: $(STAMP)
	$(PY) -m labeltool.demo --dir $(DEMO)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: $(STAMP) sysdeps
	$(PY) -m pytest -q -p no:cacheprovider

bench: $(STAMP)
	$(PY) -m bench

clean:
	rm -rf $(DEMO) .pytest_cache
