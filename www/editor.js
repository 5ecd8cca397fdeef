// @ts-check
// The scenario editor: a form over one scenario object (the JSON shape of
// quadftc-sim's Scenario). Every control's label, unit, range, step and
// choices come from the scenario's declared schema through wasm
// (`scenario_fields`, `field_range`, quadftc_sim::schema), so no range or
// label is written here: the sections without a hand-made layout (vehicle,
// emergency landing, world, aerodynamics, wind, model error) are built from
// their declarations alone, and the sections laid out by hand (the run, the
// faults, the controller, the initial state) end with a control for every
// field of theirs the hand layout did not place: a field declared tomorrow
// appears in every section, with no edit here.
// A value is checked where it is typed, then the whole scenario by the wasm
// validator, and a refusal is shown next to the field it names.
// @ts-nocheck: this form is not typed yet; www/tsconfig.json checks every other module.

import { check_scenario, field_range, preset_scenario, scenario_fields, section_default } from './pkg/quadftc_web.js';

/**
 * One end of a worked-out range.
 * @typedef {{ value: number, open: boolean }} End
 */

/**
 * A declared field (quadftc_sim::schema::Field) as wasm hands it over, with
 * the title of the schema section that declares it.
 * @typedef {{
 *   path: string, label: string, unit: string, step: number, parts: string, doc: string,
 *   kind: { type: string, choices?: { value: string, label: string }[] },
 *   section: string, default_text: string,
 * }} Declaration
 */

/**
 * A concrete path's declaration and its range in the current scenario.
 * @typedef {{ field: Declaration, label: string, min: End | null, max: End | null }} FieldRange
 */

/**
 * A refusal from the validator.
 * @typedef {{ field: string, label: string, message: string }} Refusal
 */

/**
 * Reads `faults[0].loss` or `controller.trajectory.target_m[1]` from an object.
 * @param {any} object
 * @param {string} path
 * @returns {any}
 */
export function getAt(object, path) {
  return splitPath(path).reduce((value, key) => (value == null ? undefined : value[key]), object);
}

/**
 * Writes a value at such a path, creating nothing: the path must exist.
 * @param {any} object
 * @param {string} path
 * @param {any} value
 */
export function setAt(object, path, value) {
  const keys = splitPath(path);
  const last = /** @type {string | number} */ (keys.pop());
  const parent = keys.reduce((inner, key) => inner[key], object);
  parent[last] = value;
}

/**
 * @param {string} path
 * @returns {(string | number)[]}
 */
function splitPath(path) {
  return path
    .replace(/\[(\d+)\]/g, '.$1')
    .split('.')
    .filter((key) => key !== '')
    .map((key) => (/^\d+$/.test(key) ? Number(key) : key));
}

/**
 * A DOM element with attributes (`text` sets its text, `on…` adds a listener) and children.
 * @param {string} tag
 * @param {Record<string, any>} [attributes]
 * @param {(Node | string | null | undefined | false)[]} [children]
 * @returns {HTMLElement}
 */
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

/**
 * The schema sections this file lays out by hand (the run, the faults, the
 * controller and its trajectory, the start point): the layout decides only
 * their order and special widgets (the fault rows, the waypoints); `withRest`
 * adds every field it leaves out. Every other section is built from its
 * declarations by `declaredSection`.
 */
const LAID_OUT_BY_HAND = new Set(['Run', 'Initial state', 'Faults', 'Sensors', 'Controller', 'Cascade controller']);

/** Every declared field, read once from wasm. @type {Declaration[] | null} */
let declarations = null;

/** @returns {Declaration[]} */
function allDeclarations() {
  declarations ??= /** @type {Declaration[]} */ (scenario_fields());
  return declarations;
}

/**
 * The schema's section titles in its order, each with the object path all its
 * fields lie under (`world`, `controller.emergency`).
 * @returns {{ title: string, root: string }[]}
 */
function schemaSections() {
  /** @type {Map<string, string[]>} */
  const paths = new Map();
  for (const field of allDeclarations()) {
    if (!paths.has(field.section)) paths.set(field.section, []);
    paths.get(field.section)?.push(field.path);
  }
  return [...paths].map(([title, list]) => ({ title, root: commonRoot(list) }));
}

/**
 * The longest dotted prefix shared by paths: `world.seed`, `world.camera.rate_hz` → `world`.
 * @param {string[]} paths
 */
function commonRoot(paths) {
  const split = paths.map((path) => path.replace(/\[\]/g, '').split('.'));
  const first = split[0] ?? [];
  let length = 0;
  while (length < first.length - 1 && split.every((parts) => parts.length > length + 1 && parts[length] === first[length])) length += 1;
  return first.slice(0, length).join('.');
}

/**
 * A declared default as the reference writes it (`0.9, 1.1, 1`) read back as
 * a number or numbers; null when it is not numeric.
 * @param {Declaration} field
 */
function numericDefault(field) {
  const numbers = field.default_text.split(',').map((part) => Number(part.trim()));
  if (numbers.length === 0 || numbers.some((n) => !Number.isFinite(n))) return null;
  return field.path.endsWith('[]') ? numbers : numbers[0];
}

/** The preset whose trajectory serves as each trajectory kind's default. @type {Record<string, string>} */
const TRAJECTORY_PRESETS = { hover: 'hover', heading_rate: 'paper-fig6', waypoints: 'waypoints', helix: 'helix' };

/**
 * A number as the schema's messages write it.
 * @param {number} x
 */
function numberText(x) {
  return String(x);
}

/**
 * The editor. `onChange(scenario, valid)` is called after every edit that
 * leaves the form in a consistent state.
 */
export class ScenarioEditor {
  /**
   * @param {HTMLElement} root
   * @param {(scenario: any, valid: boolean) => void} onChange
   */
  constructor(root, onChange) {
    this.root = root;
    this.onChange = onChange;
    /** @type {any} */
    this.scenario = null;
    /** Local refusals (not a number, out of range), by field path. @type {Map<string, string>} */
    this.localErrors = new Map();
    /** @type {Refusal | null} */
    this.validatorError = null;
    /** The declared sections a user has opened, by title: kept across re-renders. @type {Set<string>} */
    this.openSections = new Set();
  }

  /**
   * The declaration and worked-out range of a concrete path.
   * @param {string} path
   * @returns {FieldRange}
   */
  declared(path) {
    const range = field_range(this.scenario, path);
    if (!range) throw new Error(`no declared scenario field ${path}`);
    return range;
  }

  /**
   * Shows a scenario; the editor keeps its own copy.
   * @param {any} scenario
   */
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
      this.withRest(
        this.section('Run', [this.numberField('duration_s'), this.numberField('seed', true), this.checkField('sensors.noise')]),
        ['Run', 'Sensors'],
      ),
      this.withRest(this.faultsSection(s), ['Faults']),
      this.withRest(this.controllerSection(s), ['Controller', 'Cascade controller']),
      this.withRest(this.section('Initial state (z = 0 starts on the ground)', [this.vectorField('initial.position_m')]), ['Initial state']),
      ...schemaSections()
        .filter(({ title }) => !LAID_OUT_BY_HAND.has(title))
        .map(({ title, root }) => this.declaredSection(title, root))
        .filter((section) => section !== null),
      element('p', { class: 'editor-error', id: 'editor-error', role: 'alert' }),
    );
    this.showErrors();
  }

  /**
   * @param {string} title
   * @param {(Node | null)[]} children
   */
  section(title, children) {
    return element('fieldset', {}, [element('legend', { text: title }), ...children]);
  }

  /**
   * Ends a hand-laid-out section with a control for every field of the
   * schema sections `titles` that the scenario holds and the hand layout did
   * not place (`declaredControl`, as a declared section has it), and names
   * those edited in the JSON. A field whose key the scenario does not hold
   * belongs to another variant (another trajectory kind, the open loop) or is
   * an option left out: it gets no control. A list entry's field (`faults[].*`)
   * is placed the same way in each entry's row, marked `data-entries` with
   * the entry's path.
   * @param {HTMLElement} section
   * @param {string[]} titles
   * @returns {HTMLElement}
   */
  withRest(section, titles) {
    const fields = allDeclarations().filter((f) => titles.includes(f.section));
    /** @param {HTMLElement} container @param {Declaration[]} list @param {(path: string) => string} concrete */
    const complete = (container, list, concrete) => {
      const placed = new Set([...container.querySelectorAll('[data-field]')].map((node) => node.getAttribute('data-field')));
      /** @type {Declaration[]} */
      const elsewhere = [];
      for (const field of list) {
        const path = concrete(field.path);
        if (placed.has(path.replace(/\[\]$/, '')) || !this.holds(path.replace(/\[\]$/, ''))) continue;
        const control = this.declaredControl({ ...field, path });
        if (control === 'json') elsewhere.push({ ...field, path });
        // Before the row's or section's own buttons (Remove, + Add fault).
        else if (control !== null) container.insertBefore(control, container.querySelector(':scope > button'));
      }
      // A list widget (the waypoints) edits the entry fields it names; the JSON the rest.
      for (const widget of container.querySelectorAll('[data-entry-fields]')) {
        const edited = (widget.getAttribute('data-entry-fields') ?? '').split(' ');
        const prefix = `${widget.getAttribute('data-field')}[].`;
        elsewhere.push(...list.filter((f) => f.path.startsWith(prefix) && !/\[\]\./.test(f.path.slice(prefix.length)) && !edited.includes(f.path)));
      }
      const hint = this.jsonHint(elsewhere);
      if (hint) container.append(hint);
    };
    for (const row of section.querySelectorAll('[data-entries]')) {
      const entry = /** @type {string} */ (row.getAttribute('data-entries'));
      const list = entry.replace(/\[\d+\]$/, '[]');
      const entryFields = fields.filter((f) => f.path.startsWith(`${list}.`) && !/\[\]\./.test(f.path.slice(list.length + 1)));
      complete(/** @type {HTMLElement} */ (row), entryFields, (path) => entry + path.slice(list.length));
    }
    complete(section, fields, (path) => path);
    return section;
  }

  /**
   * Whether the scenario holds the key at a concrete path (its value may be null).
   * @param {string} path
   */
  holds(path) {
    const keys = splitPath(path);
    const last = /** @type {string | number} */ (keys.pop());
    const parent = keys.reduce((value, key) => (value == null ? undefined : value[key]), this.scenario);
    return parent != null && typeof parent === 'object' && last in parent;
  }

  /**
   * The note naming the fields edited in the JSON below, with their paths in
   * `data-json-fields`; null for none.
   * @param {Declaration[]} fields
   */
  jsonHint(fields) {
    if (fields.length === 0) return null;
    return element('p', {
      class: 'hint',
      'data-json-fields': fields.map((f) => f.path).join(' '),
      text: `In the JSON below: ${fields.map((f) => f.label).join(', ')}.`,
    });
  }

  /**
   * A section built from its declarations alone, collapsed until opened: a
   * control for every declared field the scenario holds, in declaration
   * order; the fields it leaves out and the lists of tables are named as
   * editable in the JSON below. An optional section (one wasm has a default
   * for) has a switch that adds that default or removes the section; it is
   * offered only where adding it leaves the scenario's validity as it was
   * (no emergency logic for an open-loop controller).
   * @param {string} title
   * @param {string} root
   * @returns {HTMLElement | null}
   */
  declaredSection(title, root) {
    const fallback = section_default(root);
    const present = getAt(this.scenario, root) != null;
    if (fallback !== null && !present && !this.acceptsSection(root, fallback)) return null;
    /** @type {(Node | null)[]} */
    const children = [];
    if (fallback !== null) {
      const id = `section-${root.replace(/[^a-z0-9]+/gi, '-')}`;
      const toggle = /** @type {HTMLInputElement} */ (element('input', { type: 'checkbox', id, 'data-section': root }));
      toggle.checked = present;
      toggle.addEventListener('change', () => {
        const keys = root.split('.');
        const last = /** @type {string} */ (keys.pop());
        const parent = getAt(this.scenario, keys.join('.')) ?? this.scenario;
        if (toggle.checked) parent[last] = structuredClone(fallback);
        else delete parent[last];
        this.openSections.add(title);
        this.changed(true);
      });
      children.push(element('div', { class: 'field check' }, [toggle, element('label', { for: id, text: `${title}: on` })]));
    }
    if (present) {
      /** @type {Declaration[]} */
      const elsewhere = [];
      for (const field of allDeclarations().filter((f) => f.section === title)) {
        const control = this.declaredControl(field);
        if (control === null) continue;
        if (control === 'json') elsewhere.push(field);
        else children.push(control);
      }
      children.push(this.jsonHint(elsewhere));
    }
    const details = element('details', { class: 'declared-section', 'data-section-title': title, open: this.openSections.has(title) }, [
      element('summary', { text: title }),
      element('fieldset', {}, children),
    ]);
    details.addEventListener('toggle', () => {
      if (/** @type {HTMLDetailsElement} */ (details).open) this.openSections.add(title);
      else this.openSections.delete(title);
    });
    return details;
  }

  /**
   * Whether adding an optional section at its default keeps the scenario's
   * validity as it is (the validator, not this file, knows where a section belongs).
   * @param {string} root
   * @param {any} fallback
   */
  acceptsSection(root, fallback) {
    const before = /** @type {Refusal | null} */ (check_scenario(this.scenario));
    const trial = structuredClone(this.scenario);
    const keys = root.split('.');
    const last = /** @type {string} */ (keys.pop());
    const parent = getAt(trial, keys.join('.'));
    if (parent == null || typeof parent !== 'object') return false;
    parent[last] = structuredClone(fallback);
    const after = /** @type {Refusal | null} */ (check_scenario(trial));
    return after === null || (before !== null && after.field === before.field);
  }

  /**
   * The control for one declaration in a declared section: `null` for what
   * another control shows (an element override, a belief's factor), `'json'`
   * for what is edited in the JSON (lists of tables, fields left out).
   * @param {Declaration} field
   * @returns {HTMLElement | 'json' | null}
   */
  declaredControl(field) {
    const { path } = field;
    // An element override (`initial.position_m[2]`) is part of its vector's control.
    if (/\[\d+\]$/.test(path)) return null;
    // The fields of a list's entries belong to the list.
    if (/\[\]\./.test(path)) return null;
    if (field.kind.type === 'list') return 'json';
    const parent = path.replace(/\.[^.]*$/, '');
    const parentField = allDeclarations().find((f) => f.path === parent);
    // A choice's alternative tables (a belief's `factor` or `value`) are the choice's control.
    if (parentField && parentField.kind.type === 'choice') return null;
    if (path.endsWith('[]')) {
      const vector = path.slice(0, -2);
      return Array.isArray(getAt(this.scenario, vector)) ? this.vectorField(vector) : 'json';
    }
    const value = getAt(this.scenario, path);
    if (value == null) return 'json';
    switch (field.kind.type) {
      case 'number':
        return this.numberField(path);
      case 'integer':
        return this.numberField(path, true);
      case 'flag':
        return this.checkField(path);
      case 'choice':
        return this.alternativesField(field);
      default:
        return 'json';
    }
  }

  /**
   * A choice, and where the schema declares tables beside its values
   * (`model_error.mass_kg`: `"exact"`, `{ factor }` or `{ value }`), those
   * tables as further options, each with its number or vector control. A
   * table picked starts at its declared default.
   * @param {Declaration} field
   */
  alternativesField(field) {
    const { path } = field;
    const tables = allDeclarations().filter((f) => f.path.replace(/\[\]$/, '').replace(/\.[^.]*$/, '') === path && f.path !== path);
    if (tables.length === 0) return this.selectField(path);
    const value = getAt(this.scenario, path);
    const keyOf = (/** @type {Declaration} */ f) => f.path.replace(/\[\]$/, '').split('.').pop() ?? '';
    const current = typeof value === 'object' && value !== null ? Object.keys(value)[0] : String(value);
    /** @type {[string, string][]} */
    const options = [
      ...(field.kind.choices ?? []).map((c) => /** @type {[string, string]} */ ([c.value, c.label])),
      ...tables.map((f) => /** @type {[string, string]} */ ([`=${keyOf(f)}`, f.label])),
    ];
    const select = this.selectField(path, options, String, (picked) => {
      const table = tables.find((f) => `=${keyOf(f)}` === picked);
      setAt(this.scenario, path, table ? { [keyOf(table)]: numericDefault(table) } : picked);
      return true;
    });
    const control = select.querySelector('select');
    if (control) {
      for (const option of control.options) option.selected = option.value === current || option.value === `=${current}`;
    }
    const chosen = tables.find((f) => keyOf(f) === current);
    if (!chosen) return select;
    const inner = `${path}.${current}`;
    return element('div', { class: 'alternatives' }, [select, chosen.path.endsWith('[]') ? this.vectorField(inner) : this.numberField(inner)]);
  }

  /** @param {any} s */
  faultsSection(s) {
    const rotor = (/** @type {number} */ i) => {
      const { min, max } = this.declared(`faults[${i}].rotor`);
      /** @type {[number, string][]} */
      const rotors = [];
      for (let r = min?.value ?? 1; r <= (max?.value ?? 4); r += 1) rotors.push([r, `rotor ${r}`]);
      return this.selectField(`faults[${i}].rotor`, rotors, Number);
    };
    const rows = s.faults.map((/** @type {any} */ _fault, /** @type {number} */ i) =>
      element('div', { class: 'fault-row', 'data-fault': i, 'data-entries': `faults[${i}]` }, [
        element('span', { class: 'fault-title', text: `Fault ${i + 1}` }),
        rotor(i),
        this.numberField(`faults[${i}].loss`),
        this.numberField(`faults[${i}].at_s`),
        this.numberField(`faults[${i}].ramp_s`),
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
    const faultsMax = this.declared('faults').max?.value ?? Infinity;
    const add = element('button', {
      type: 'button',
      class: 'small',
      id: 'add-fault',
      text: '+ Add fault',
      disabled: s.faults.length >= faultsMax,
      onclick: () => {
        const at = Math.min(10, this.scenario.duration_s / 2);
        this.scenario.faults.push({ rotor: 2, loss: 0.3, at_s: at, ramp_s: 0 });
        this.changed(true);
      },
    });
    const none = s.faults.length === 0 ? element('p', { class: 'hint', text: 'No fault: a healthy flight.' }) : null;
    const section = this.section('Rotor faults (eqs. 9-10)', [none, ...rows, add]);
    // The rows and the add button are the list's control.
    section.dataset.field = 'faults';
    return section;
  }

  /** @param {any} s */
  controllerSection(s) {
    const controller = s.controller;
    const kind = this.selectField(
      'controller.kind',
      null,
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
          text: 'Open loop: the rotors hold the commanded speeds, then each entry of the schedule from its time on.',
        }),
      ]);
    }
    return this.section('Controller', [
      kind,
      this.selectField('controller.rate_loop'),
      this.checkField('controller.fdi'),
      this.numberField('controller.fdi_delay_s'),
      this.numberField('controller.fdi_threshold_degps'),
      this.trajectoryFields(controller.trajectory),
    ]);
  }

  /** @param {any} trajectory */
  trajectoryFields(trajectory) {
    const kind = this.selectField('controller.trajectory.kind', null, String, (value) => {
      this.scenario.controller.trajectory = preset_scenario(TRAJECTORY_PRESETS[value]).controller.trajectory;
      return true;
    });
    const p = 'controller.trajectory.';
    /** @type {Record<string, () => HTMLElement[]>} */
    const fields = {
      hover: () => [element('p', { class: 'hint', text: 'Holds the initial position and heading.' })],
      heading_rate: () => [
        this.vectorField(`${p}target_m`),
        this.numberField(`${p}move_start_s`),
        this.numberField(`${p}move_duration_s`),
        this.numberField(`${p}yaw_rate_radps`),
      ],
      waypoints: () => [this.waypointsField(`${p}points`), this.numberField(`${p}cruise_speed_mps`), this.numberField(`${p}hold_s`)],
      helix: () => [
        this.vectorField(`${p}center_m`),
        this.numberField(`${p}angular_rate_radps`),
        this.numberField(`${p}climb_rate_mps`),
        this.numberField(`${p}ramp_s`),
      ],
    };
    return element('div', { class: 'trajectory' }, [kind, ...(fields[trajectory.kind] || (() => []))()]);
  }

  /**
   * A labelled control with its unit/range text and an error slot.
   * @param {string} path
   * @param {string} label
   * @param {string} hint
   * @param {HTMLElement} control
   */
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
   * The unit and range of a field as its hint shows them: `s · 0 to 20`.
   * @param {FieldRange} range
   */
  static hint(range) {
    const low = range.min ? numberText(range.min.value) : '−∞';
    const high = range.max ? numberText(range.max.value) : '∞';
    const text = range.min || range.max ? `${low} to ${high}` : '';
    return [range.field.unit, text].filter((part) => part !== '').join(' · ');
  }

  /**
   * A number with its declared label, unit, step and range. The range is
   * worked out again from the scenario whenever the value is checked, so
   * editing the duration moves an onset's upper end.
   * @param {string} path
   * @param {boolean} [integer] a whole number
   */
  numberField(path, integer = false) {
    const range = this.declared(path);
    const input = /** @type {HTMLInputElement} */ (
      element('input', {
        type: 'number',
        inputmode: integer ? 'numeric' : 'decimal',
        min: range.min?.value,
        max: range.max?.value,
        step: range.field.step || 'any',
        value: String(getAt(this.scenario, path)),
        'aria-label': range.label,
      })
    );
    input.addEventListener('input', () => {
      const now = this.declared(path);
      input.min = now.min ? String(now.min.value) : '';
      input.max = now.max ? String(now.max.value) : '';
      this.numberEdited(path, input.value, integer);
    });
    return this.wrap(path, range.field.label, ScenarioEditor.hint(range), input);
  }

  /**
   * An array of numbers, one input per element, named by the declaration's parts.
   * @param {string} path
   */
  vectorField(path) {
    const values = getAt(this.scenario, path);
    const ranges = values.map((/** @type {number} */ _v, /** @type {number} */ i) => this.declared(`${path}[${i}]`));
    const names = ranges[0].field.parts.split(' ');
    const parts = ranges.map((/** @type {FieldRange} */ range, /** @type {number} */ i) => {
      const itemPath = `${path}[${i}]`;
      const input = /** @type {HTMLInputElement} */ (
        element('input', {
          type: 'number',
          inputmode: 'decimal',
          min: range.min?.value,
          max: range.max?.value,
          step: range.field.step || 'any',
          value: String(values[i]),
          'aria-label': `${range.label} [${range.field.unit}]`,
          'data-path': itemPath,
          id: `field-${itemPath.replace(/[^a-z0-9]+/gi, '-')}`,
        })
      );
      input.addEventListener('input', () => this.numberEdited(itemPath, input.value, false));
      return element('span', { class: 'vector-part' }, [element('span', { class: 'axis', text: names[i] ?? String(i + 1) }), input]);
    });
    const group = element('div', { class: 'vector' }, parts);
    const errors = ranges.map((/** @type {FieldRange} */ _r, /** @type {number} */ i) =>
      element('span', { class: 'field-error', role: 'alert', 'data-error-for': `${path}[${i}]` }),
    );
    return element('div', { class: 'field', 'data-field': path }, [
      element('span', { class: 'label-row' }, [
        element('span', { class: 'label', text: `${ranges[0].field.label}: ${names.join(', ')}` }),
        element('span', { class: 'unit', text: ScenarioEditor.hint(ranges[0]) }),
      ]),
      group,
      ...errors,
    ]);
  }

  /** @param {string} path */
  waypointsField(path) {
    const text = getAt(this.scenario, path)
      .map((/** @type {any} */ point) => [...point.position_m, point.yaw_rad ?? 0].join(' '))
      .join('\n');
    const declared = this.declared(path);
    const area = /** @type {HTMLTextAreaElement} */ (element('textarea', { rows: 4, spellcheck: 'false' }));
    area.value = text;
    area.addEventListener('input', () => {
      const lines = area.value.split('\n').map((line) => line.trim()).filter((line) => line !== '');
      const points = [];
      for (const [i, line] of lines.entries()) {
        const numbers = line.split(/[\s,]+/).map(Number);
        if ((numbers.length !== 3 && numbers.length !== 4) || numbers.some((n) => !Number.isFinite(n))) {
          this.localErrors.set(path, `line ${i + 1}: write x y z [m] and optionally yaw [rad], numbers only`);
          this.showErrors();
          // Run follows every refusal, the form's own as the validator's.
          this.onChange(this.value(), false);
          return;
        }
        points.push({ position_m: numbers.slice(0, 3), yaw_rad: numbers[3] ?? 0 });
      }
      this.localErrors.delete(path);
      setAt(this.scenario, path, points);
      this.changed(false);
    });
    const count = `${declared.min?.value ?? 0} to ${declared.max?.value ?? '∞'}`;
    const field = this.wrap(path, declared.field.label, `one per line: x y z [m] yaw [rad]; ${count}`, area);
    // What each line holds; `withRest` sends any other entry field to the JSON.
    field.dataset.entryFields = `${path}[].position_m[] ${path}[].yaw_rad`;
    return field;
  }

  /** @param {string} path */
  checkField(path) {
    const label = this.declared(path).field.label;
    const input = /** @type {HTMLInputElement} */ (element('input', { type: 'checkbox' }));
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
   * A select over the declared choices (or `options`). `onPick(value)` may
   * rewrite the scenario itself (and return true to re-render); otherwise
   * the value is stored at `path`.
   * @param {string} path
   * @param {[string | number, string][] | null} [options]
   * @param {(text: string) => any} [parse]
   * @param {((value: any) => boolean) | null} [onPick]
   */
  selectField(path, options = null, parse = String, onPick = null) {
    const declared = this.declared(path).field;
    const choices = options ?? (declared.kind.choices ?? []).map((c) => /** @type {[string, string]} */ ([c.value, c.label]));
    const current = String(getAt(this.scenario, path));
    const select = /** @type {HTMLSelectElement} */ (element(
      'select',
      // Named as the number fields are ("Fault 2 · Rotor"), so two faults' rotors are told apart.
      { 'aria-label': this.declared(path).label },
      choices.map(([value, text]) => {
        const option = /** @type {HTMLOptionElement} */ (element('option', { value: String(value), text }));
        option.selected = String(value) === current;
        return option;
      }),
    ));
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
    return this.wrap(path, declared.label, '', select);
  }

  /**
   * Stores a typed number. Its range is checked by the validator the worker
   * shares (`check_scenario`), whose message names the field by its label;
   * only what is not a number at all is refused here, since it cannot be
   * stored.
   * @param {string} path
   * @param {string} text
   * @param {boolean} integer
   */
  numberEdited(path, text, integer) {
    const value = Number(text);
    if (text.trim() === '' || !Number.isFinite(value)) {
      this.localErrors.set(path, 'enter a number');
    } else if (integer && !Number.isSafeInteger(value)) {
      this.localErrors.set(path, 'enter a whole number');
    } else {
      this.localErrors.delete(path);
      setAt(this.scenario, path, value);
      this.changed(false);
      return;
    }
    this.showErrors();
    this.onChange(this.value(), false);
  }

  /**
   * After an edit: re-render if the form's shape changed, then validate.
   * @param {boolean} reshaped
   */
  changed(reshaped) {
    if (reshaped) this.render();
    this.validate();
  }

  validate() {
    this.validatorError = /** @type {Refusal | null} */ (check_scenario(this.scenario));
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
