// The scenario editor: a form over one scenario object (the JSON shape of
// quadftc-sim's Scenario). Every control is labelled with its unit and range;
// a value is checked where it is typed, then the whole scenario by the wasm
// validator, and a refusal is shown next to the field it names.
// @ts-nocheck: this form is not typed yet; www/tsconfig.json checks every other module.

import { check_scenario, preset_scenario } from './pkg/quadftc_web.js';

/** Reads `faults[0].loss` or `controller.trajectory.target_m[1]` from an object. */
export function getAt(object, path) {
  return splitPath(path).reduce((value, key) => (value == null ? undefined : value[key]), object);
}

/** Writes a value at such a path, creating nothing: the path must exist. */
export function setAt(object, path, value) {
  const keys = splitPath(path);
  const last = keys.pop();
  const parent = keys.reduce((inner, key) => inner[key], object);
  parent[last] = value;
}

function splitPath(path) {
  return path
    .replace(/\[(\d+)\]/g, '.$1')
    .split('.')
    .filter((key) => key !== '')
    .map((key) => (/^\d+$/.test(key) ? Number(key) : key));
}

/** A DOM element with attributes (`text` sets its text, `on…` adds a listener) and children. */
export function element(tag, attributes = {}, children = []) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes)) {
    if (name === 'text') node.textContent = value;
    else if (name.startsWith('on')) node.addEventListener(name.slice(2), value);
    else if (value !== undefined && value !== null && value !== false) node.setAttribute(name, value === true ? '' : value);
  }
  for (const child of children) if (child) node.append(child);
  return node;
}

/** The trajectory kinds, with the preset whose trajectory serves as their default. */
const TRAJECTORIES = [
  { kind: 'hover', label: 'Hover (hold the initial point)', preset: 'hover' },
  { kind: 'heading_rate', label: 'Move while turning (section 5)', preset: 'paper-fig6' },
  { kind: 'waypoints', label: 'Waypoints', preset: 'waypoints' },
  { kind: 'helix', label: 'Helix', preset: 'helix' },
];

/**
 * The editor. `onChange(scenario, valid)` is called after every edit that
 * leaves the form in a consistent state.
 */
export class ScenarioEditor {
  constructor(root, onChange) {
    this.root = root;
    this.onChange = onChange;
    this.scenario = null;
    /** Local refusals (not a number, out of range), by field path. */
    this.localErrors = new Map();
    this.validatorError = null;
  }

  /** Shows a scenario; the editor keeps its own copy. */
  load(scenario) {
    this.scenario = structuredClone(scenario);
    this.localErrors.clear();
    this.render();
    this.validate();
  }

  /** A copy of the scenario as edited. */
  value() {
    return structuredClone(this.scenario);
  }

  /** True when nothing is refused. */
  isValid() {
    return this.localErrors.size === 0 && this.validatorError === null;
  }

  render() {
    const s = this.scenario;
    // The rebuilt controls all show accepted values, so no refusal typed
    // into the old ones still stands (and fault indices may have moved).
    this.localErrors.clear();
    this.root.replaceChildren(
      this.section('Run', [
        this.numberField('duration_s', 'Duration', 's', { min: 0.01, max: 600, step: 1 }),
        this.integerField('seed', 'Noise seed', { min: 0, max: 9007199254740991 }),
        this.checkField('sensors.noise', 'Sensor noise and biases'),
      ]),
      this.faultsSection(s),
      this.controllerSection(s),
      this.section('Initial position (z = 0 starts on the ground)', [
        this.vectorField('initial.position_m', ['x', 'y', 'z'], 'm', { min: -1e5, max: 1e5, step: 0.5 }, [
          null,
          null,
          { min: 0 },
        ]),
      ]),
      element('p', { class: 'editor-error', id: 'editor-error', role: 'alert' }),
    );
    this.showErrors();
  }

  section(title, children) {
    return element('fieldset', {}, [element('legend', { text: title }), ...children]);
  }

  faultsSection(s) {
    const rows = s.faults.map((fault, i) =>
      element('div', { class: 'fault-row', 'data-fault': i }, [
        element('span', { class: 'fault-title', text: `Fault ${i + 1}` }),
        this.selectField(`faults[${i}].rotor`, 'Rotor', [1, 2, 3, 4].map((r) => [r, `rotor ${r}`]), Number),
        this.numberField(`faults[${i}].loss`, 'Loss f', '', { min: 0, max: 1, step: 0.05 }),
        this.numberField(`faults[${i}].at_s`, 'Onset', 's', { min: 0, max: (now) => now.duration_s, step: 0.5 }),
        this.numberField(`faults[${i}].ramp_s`, 'Ramp', 's (0 = sudden)', { min: 0, max: 600, step: 0.5 }),
        element('button', {
          type: 'button',
          class: 'small danger',
          text: 'Remove',
          'aria-label': `Remove fault ${i + 1}`,
          onclick: () => {
            this.scenario.faults.splice(i, 1);
            this.changed(true);
          },
        }),
      ]),
    );
    const add = element('button', {
      type: 'button',
      class: 'small',
      id: 'add-fault',
      text: '+ Add fault',
      onclick: () => {
        const at = Math.min(10, this.scenario.duration_s / 2);
        this.scenario.faults.push({ rotor: 2, loss: 0.3, at_s: at, ramp_s: 0 });
        this.changed(true);
      },
    });
    const none = s.faults.length === 0 ? element('p', { class: 'hint', text: 'No fault: a healthy flight.' }) : null;
    return this.section('Rotor faults (eqs. 9-10)', [none, ...rows, add]);
  }

  controllerSection(s) {
    const controller = s.controller;
    const kind = this.selectField(
      'controller.kind',
      'Controller',
      [
        ['cascade', 'Fault-tolerant cascade (section 4)'],
        ['open_loop', 'Open loop (fixed rotor speeds)'],
      ],
      String,
      (value) => {
        this.scenario.controller =
          value === 'cascade'
            ? preset_scenario('hover').controller
            : { kind: 'open_loop' };
        return true;
      },
    );
    if (controller.kind !== 'cascade') {
      return this.section('Controller', [
        kind,
        element('p', {
          class: 'hint',
          text: 'Open loop: the rotors hold the speeds of the scenario (edit them in the JSON below).',
        }),
      ]);
    }
    return this.section('Controller', [
      kind,
      this.selectField('controller.rate_loop', 'Rate loop', [
        ['sliding_mode', 'Adaptive sliding mode (eqs. 14-19)'],
        ['pid', 'PID baseline'],
      ]),
      this.checkField('controller.fdi', 'Fault detection and identification (section 4.4)'),
      this.numberField('controller.fdi_delay_s', 'Identification delay', `s (at least Ts = ${s.control_period_s} s)`, {
        min: (now) => now.control_period_s,
        max: (now) => now.duration_s,
        step: 0.01,
      }),
      this.numberField('controller.fdi_threshold_degps', 'Detection threshold', '°/s', { min: 0.01, max: 180, step: 0.5 }),
      this.trajectoryFields(controller.trajectory),
    ]);
  }

  trajectoryFields(trajectory) {
    const kind = this.selectField(
      'controller.trajectory.kind',
      'Trajectory',
      TRAJECTORIES.map((t) => [t.kind, t.label]),
      String,
      (value) => {
        const choice = TRAJECTORIES.find((t) => t.kind === value);
        this.scenario.controller.trajectory = preset_scenario(choice.preset).controller.trajectory;
        return true;
      },
    );
    const p = 'controller.trajectory.';
    const fields = {
      hover: () => [element('p', { class: 'hint', text: 'Holds the initial position and heading.' })],
      heading_rate: () => [
        this.vectorField(`${p}target_m`, ['x', 'y', 'h'], 'm', { min: -1e4, max: 1e4, step: 0.5 }),
        this.numberField(`${p}move_start_s`, 'Move starts at', 's', { min: 0, max: 600, step: 0.5 }),
        this.numberField(`${p}move_duration_s`, 'Move lasts', 's', { min: 0.5, max: 600, step: 0.5 }),
        this.numberField(`${p}yaw_rate_radps`, 'Heading rate', 'rad/s', { min: -1, max: 1, step: 0.01 }),
      ],
      waypoints: () => [
        this.waypointsField(`${p}points`),
        this.numberField(`${p}cruise_speed_mps`, 'Cruise speed', 'm/s', { min: 0.1, max: 20, step: 0.1 }),
        this.numberField(`${p}hold_s`, 'Hold at each point', 's', { min: 0, max: 600, step: 0.5 }),
      ],
      helix: () => [
        this.vectorField(`${p}center_m`, ['x', 'y'], 'm', { min: -1e4, max: 1e4, step: 0.5 }),
        this.numberField(`${p}angular_rate_radps`, 'Angular rate', 'rad/s', { min: -2, max: 2, step: 0.05 }),
        this.numberField(`${p}climb_rate_mps`, 'Climb rate', 'm/s', { min: -5, max: 5, step: 0.1 }),
        this.numberField(`${p}ramp_s`, 'Ramp-up time', 's', { min: 0, max: 600, step: 0.5 }),
      ],
    };
    return element('div', { class: 'trajectory' }, [kind, ...(fields[trajectory.kind] || (() => []))()]);
  }

  /** A labelled control with its unit/range text and an error slot. */
  wrap(path, label, hint, control) {
    const id = `field-${path.replace(/[^a-z0-9]+/gi, '-')}`;
    control.id = id;
    control.dataset.path = path;
    return element('div', { class: 'field', 'data-field': path }, [
      element('label', { for: id }, [element('span', { class: 'label', text: label }), hint ? element('span', { class: 'unit', text: hint }) : null]),
      control,
      element('span', { class: 'field-error', role: 'alert', 'data-error-for': path }),
    ]);
  }

  /**
   * A number with its unit and range. A bound may be a function of the
   * scenario (an onset up to the duration), read when the value is checked,
   * so editing the duration moves it.
   */
  numberField(path, label, unit, { min, max, step }) {
    const bound = (b) => (typeof b === 'function' ? b(this.scenario) : b);
    const input = element('input', {
      type: 'number',
      inputmode: 'decimal',
      min: bound(min),
      max: bound(max),
      step: step ?? 'any',
      value: String(getAt(this.scenario, path)),
    });
    input.addEventListener('input', () => {
      input.min = bound(min);
      input.max = bound(max);
      this.numberEdited(path, input.value, bound(min), bound(max), unit, false);
    });
    const range = typeof max === 'function' ? `${bound(min)} to ${unit === 's' || unit.startsWith('s ') ? 'the duration' : bound(max)}` : `${bound(min)} to ${bound(max)}`;
    return this.wrap(path, label, unit ? `${unit} · ${range}` : range, input);
  }

  integerField(path, label, { min, max }) {
    const input = element('input', { type: 'number', inputmode: 'numeric', min, max, step: 1, value: String(getAt(this.scenario, path)) });
    input.addEventListener('input', () => this.numberEdited(path, input.value, min, max, '', true));
    return this.wrap(path, label, `whole number · ${min} to 2^53 − 1`, input);
  }

  vectorField(path, names, unit, range, overrides = []) {
    const values = getAt(this.scenario, path);
    const parts = names.map((name, i) => {
      const { min, max } = { ...range, ...(overrides[i] || {}) };
      const itemPath = `${path}[${i}]`;
      const input = element('input', {
        type: 'number',
        inputmode: 'decimal',
        min,
        max,
        step: range.step,
        value: String(values[i]),
        'aria-label': `${name} [${unit}]`,
        'data-path': itemPath,
        id: `field-${itemPath.replace(/[^a-z0-9]+/gi, '-')}`,
      });
      input.addEventListener('input', () => this.numberEdited(itemPath, input.value, min, max, unit, false));
      return element('span', { class: 'vector-part' }, [element('span', { class: 'axis', text: name }), input]);
    });
    const group = element('div', { class: 'vector' }, parts);
    const errors = names.map((_, i) => element('span', { class: 'field-error', role: 'alert', 'data-error-for': `${path}[${i}]` }));
    return element('div', { class: 'field', 'data-field': path }, [
      element('span', { class: 'label-row' }, [
        element('span', { class: 'label', text: names.join(', ') }),
        element('span', { class: 'unit', text: `${unit} · ${range.min} to ${range.max}` }),
      ]),
      group,
      ...errors,
    ]);
  }

  waypointsField(path) {
    const text = getAt(this.scenario, path)
      .map((point) => [...point.position_m, point.yaw_rad ?? 0].join(' '))
      .join('\n');
    const area = element('textarea', { rows: 4, spellcheck: 'false' });
    area.value = text;
    area.addEventListener('input', () => {
      const lines = area.value.split('\n').map((line) => line.trim()).filter((line) => line !== '');
      const points = [];
      for (const [i, line] of lines.entries()) {
        const numbers = line.split(/[\s,]+/).map(Number);
        if ((numbers.length !== 3 && numbers.length !== 4) || numbers.some((n) => !Number.isFinite(n))) {
          this.localErrors.set(path, `line ${i + 1}: write x y z [m] and optionally yaw [rad], numbers only`);
          this.showErrors();
          return;
        }
        points.push({ position_m: numbers.slice(0, 3), yaw_rad: numbers[3] ?? 0 });
      }
      this.localErrors.delete(path);
      setAt(this.scenario, path, points);
      this.changed(false);
    });
    return this.wrap(path, 'Waypoints', 'one per line: x y z [m] yaw [rad]; 1 to 16', area);
  }

  checkField(path, label) {
    const input = element('input', { type: 'checkbox' });
    input.checked = Boolean(getAt(this.scenario, path));
    input.addEventListener('change', () => {
      setAt(this.scenario, path, input.checked);
      this.changed(false);
    });
    const id = `field-${path.replace(/[^a-z0-9]+/gi, '-')}`;
    input.id = id;
    input.dataset.path = path;
    return element('div', { class: 'field check', 'data-field': path }, [
      input,
      element('label', { for: id, text: label }),
      element('span', { class: 'field-error', role: 'alert', 'data-error-for': path }),
    ]);
  }

  /**
   * A select. `onPick(value)` may rewrite the scenario itself (and return
   * true to re-render); otherwise the value is stored at `path`.
   */
  selectField(path, label, options, parse = String, onPick = null) {
    const current = String(getAt(this.scenario, path));
    const select = element(
      'select',
      {},
      options.map(([value, text]) => {
        const option = element('option', { value: String(value), text });
        option.selected = String(value) === current;
        return option;
      }),
    );
    select.addEventListener('change', () => {
      const value = parse(select.value);
      if (onPick) {
        onPick(value);
        this.changed(true);
      } else {
        setAt(this.scenario, path, value);
        this.changed(false);
      }
    });
    return this.wrap(path, label, '', select);
  }

  numberEdited(path, text, min, max, unit, integer) {
    const value = Number(text);
    if (text.trim() === '' || !Number.isFinite(value)) {
      this.localErrors.set(path, 'enter a number');
    } else if (integer && !Number.isSafeInteger(value)) {
      this.localErrors.set(path, 'enter a whole number');
    } else if (value < min || value > max) {
      this.localErrors.set(path, `must be within ${min} to ${max}${unit && !unit.includes(' ') ? ` ${unit}` : ''}, got ${value}`);
    } else {
      this.localErrors.delete(path);
      setAt(this.scenario, path, value);
      this.changed(false);
      return;
    }
    this.showErrors();
    this.onChange(this.value(), false);
  }

  /** After an edit: re-render if the form's shape changed, then validate. */
  changed(reshaped) {
    if (reshaped) this.render();
    this.validate();
  }

  validate() {
    const refusal = check_scenario(this.scenario);
    this.validatorError = refusal;
    this.showErrors();
    this.onChange(this.value(), this.isValid());
  }

  /** Puts each message next to its field; one with no field in the form goes below it. */
  showErrors() {
    for (const slot of this.root.querySelectorAll('.field-error')) slot.textContent = '';
    for (const field of this.root.querySelectorAll('[data-path]')) field.removeAttribute('aria-invalid');
    const general = this.root.querySelector('#editor-error');
    if (general) general.textContent = '';
    const messages = new Map(this.localErrors);
    if (this.validatorError && !messages.has(this.validatorError.field)) {
      messages.set(this.validatorError.field, this.validatorError.message);
    }
    for (const [path, message] of messages) {
      const slot = this.root.querySelector(`[data-error-for="${CSS.escape(path)}"]`)
        || this.root.querySelector(`[data-error-for^="${CSS.escape(path)}["]`);
      const control = this.root.querySelector(`[data-path="${CSS.escape(path)}"]`);
      if (control) control.setAttribute('aria-invalid', 'true');
      if (slot) slot.textContent = message;
      else if (general) general.textContent = message;
    }
  }
}
