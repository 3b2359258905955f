#!/usr/bin/env python3
"""Reads a JUnit XML report with junitparser (an independent reader) and prints it as JSON:
per testsuite its name, counts, properties, system-out and testcases (name, classname, result
kind and message, properties). Usage: read_junit.py REPORT.xml"""
import json
import sys

from junitparser import JUnitXml, TestSuite


def main():
    xml = JUnitXml.fromfile(sys.argv[1])
    suites = [xml] if isinstance(xml, TestSuite) else list(xml)
    out = []
    for suite in suites:
        cases = []
        for case in suite:
            results = [{"kind": type(r).__name__.lower(), "message": r.message, "type": r.type}
                       for r in case.result]
            props = {}
            props_el = case._elem.find("properties")
            if props_el is not None:
                props = {p.get("name"): p.get("value") for p in props_el.findall("property")}
            cases.append({"name": case.name, "classname": case.classname,
                          "results": results, "properties": props,
                          "system_out": case.system_out})
        out.append({
            "name": suite.name, "tests": suite.tests, "failures": suite.failures,
            "errors": suite.errors, "skipped": suite.skipped, "time": suite.time,
            "properties": {p.name: p.value for p in suite.properties()},
            "system_out": suite._elem.findtext("system-out"), "cases": cases,
        })
    print(json.dumps(out))


if __name__ == "__main__":
    main()
